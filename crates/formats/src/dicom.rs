//! DICOM input through dicom-rs: a directory holding one series of single-frame grey images
//! (CT, MR, PET…), one z-slice per file, files in any order.
//!
//! [`open_dicom`] reads the header of every file first (up to the pixel data, never the
//! pixels), then decodes the pixel data one file at a time as the slices are read.
//!
//! * Files without the DICOM preamble (`DICM` at byte 128) are ignored, and so are DICOM files
//!   without an image (a DICOMDIR, reports); both are counted in [`DicomSource::notes`].
//! * A directory with several series is refused with a message listing them (UID,
//!   description, file count) unless [`InputOptions::series`] picks one; then the files of
//!   the other series are not checked beyond their SeriesInstanceUID.
//! * Slices are sorted by their position along the slice normal: ImagePositionPatient ·
//!   (row direction × column direction), both from ImageOrientationPatient. Slice spacing is
//!   the mean distance between neighbours, from those positions (not SliceThickness); a gap
//!   differing from the median gap by more than 1% or 0.01 mm, whichever is larger, is refused
//!   with a message giving it, as are slices at one position, slices that are not parallel and slices
//!   shifted within their plane (gantry tilt).
//! * Voxel x runs along a row (the column index), y down the columns (the row index), z along
//!   the normal. Spacing x,y come from PixelSpacing, which DICOM gives as (row spacing, column
//!   spacing), i.e. (y, x). The origin is the first slice's ImagePositionPatient; the
//!   orientation itself is not kept (a brickcast store has no direction matrix).
//! * RescaleSlope and RescaleIntercept (default 1 and 0) are applied. The output type is the
//!   first of **i16**, **u16** that holds every rescaled value exactly — slope and intercept
//!   integers, and the values' range (from BitsStored, or when that range does not fit, from a
//!   first pass over the pixels) inside the type — else **f32** (slope × value + intercept,
//!   computed in f64, rounded to f32). CT in Hounsfield units is i16.
//! * Transfer syntaxes: the uncompressed ones (implicit and explicit VR little endian, explicit
//!   VR big endian, deflated) and the compressed ones the pure-Rust codecs decode: RLE Lossless
//!   and JPEG baseline, extended and lossless (through `jpeg-decoder`). Anything else (JPEG
//!   2000, JPEG-LS, JPEG XL, video) is refused with the syntax's name.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use brickcast_store::{GeometryError, InputError, VolumeMeta, VolumeSource, VoxelType, MAX_DIM};
use dicom_core::header::HasLength;
use dicom_dictionary_std::tags;
use dicom_object::{DefaultDicomObject, InMemDicomObject, OpenFileOptions, Tag};
use dicom_pixeldata::PixelDecoder;
use dicom_transfer_syntax_registry::{TransferSyntaxIndex, TransferSyntaxRegistry};

use crate::InputOptions;

/// Largest relative deviation of a gap from the mean gap accepted as even.
pub const GAP_TOLERANCE_REL: f64 = 0.01;
/// Smallest absolute deviation (mm) of a gap from the mean gap refused as uneven.
pub const GAP_TOLERANCE_MM: f64 = 0.01;

fn format_err(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Format {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

fn unsupported(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Unsupported {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

/// An error and its sources on one line (`a: b: c`), repeated messages said once.
fn chain(e: &dyn std::error::Error) -> String {
    let mut parts: Vec<String> = vec![e.to_string()];
    let mut cur = e.source();
    while let Some(s) = cur {
        let m = s.to_string();
        if !parts.iter().any(|p| p.contains(&m)) {
            parts.push(m);
        }
        cur = s.source();
    }
    parts.join(": ").replace('\n', " ")
}

/// What brickcast needs from one file's header.
#[derive(Clone, Debug)]
struct Slice {
    path: PathBuf,
    series: String,
    description: String,
    rows: u16,
    cols: u16,
    bits_allocated: u16,
    bits_stored: u16,
    high_bit: u16,
    signed: bool,
    position: [f64; 3],
    orientation: [f64; 6],
    pixel_spacing: [f64; 2],
    slope: f64,
    intercept: f64,
    thickness: Option<f64>,
    between: Option<f64>,
}

impl Slice {
    /// The smallest and largest stored value BitsStored allows.
    fn stored_range(&self) -> (f64, f64) {
        let b = self.bits_stored as i32;
        if self.signed {
            (-(2f64.powi(b - 1)), 2f64.powi(b - 1) - 1.0)
        } else {
            (0.0, 2f64.powi(b) - 1.0)
        }
    }

    /// The rescaled range of stored values `lo..=hi`.
    fn rescaled(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (a, b) = (
            self.slope * lo + self.intercept,
            self.slope * hi + self.intercept,
        );
        (a.min(b), a.max(b))
    }

    fn integer_rescale(&self) -> bool {
        self.slope.fract() == 0.0 && self.intercept.fract() == 0.0
    }

    fn layout(&self) -> String {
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

/// Whether the file starts with the 128-byte preamble and `DICM`.
fn has_preamble(path: &Path) -> bool {
    let mut head = [0u8; 132];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head[128..] == b"DICM"
}

fn elem_str(obj: &InMemDicomObject, tag: Tag) -> Option<String> {
    obj.element_opt(tag)
        .ok()
        .flatten()
        .and_then(|e| e.to_str().ok())
        .map(|s| s.trim_end_matches(['\0', ' ']).trim().to_string())
        .filter(|s| !s.is_empty())
}

fn elem_floats(obj: &InMemDicomObject, tag: Tag) -> Result<Option<Vec<f64>>, String> {
    match obj.element_opt(tag) {
        Ok(Some(e)) if e.is_empty() => Ok(None),
        Ok(Some(e)) => e
            .to_multi_float64()
            .map(Some)
            .map_err(|err| format!("{} is not a number: {err}", tag_name(tag))),
        _ => Ok(None),
    }
}

fn elem_u16(obj: &InMemDicomObject, tag: Tag) -> Result<Option<u16>, String> {
    match obj.element_opt(tag) {
        Ok(Some(e)) if e.is_empty() => Ok(None),
        Ok(Some(e)) => e
            .to_int::<u16>()
            .map(Some)
            .map_err(|err| format!("{} is not a 16-bit integer: {err}", tag_name(tag))),
        _ => Ok(None),
    }
}

fn tag_name(tag: Tag) -> String {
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
        _ => "",
    };
    format!("{name} ({:04X},{:04X})", tag.group(), tag.element())
}

/// The name of a transfer syntax for messages: its registered name and UID.
fn syntax_name(uid: &str) -> String {
    match TransferSyntaxRegistry.get(uid) {
        Some(ts) => format!("{} ({uid})", ts.name()),
        None => format!("unknown transfer syntax {uid}"),
    }
}

/// Refuses a transfer syntax whose pixel data no codec brickcast has decodes.
fn check_syntax(path: &Path, uid: &str) -> Result<(), InputError> {
    match TransferSyntaxRegistry.get(uid) {
        Some(ts) if ts.can_decode_all() => Ok(()),
        Some(_) => Err(unsupported(
            path,
            format!(
                "transfer syntax {} (brickcast decodes uncompressed, deflated, RLE and JPEG \
                 baseline/extended/lossless DICOM)",
                syntax_name(uid)
            ),
        )),
        None => Err(unsupported(path, syntax_name(uid))),
    }
}

/// What a file in the directory is.
enum Scanned {
    Image(Box<Slice>),
    /// A file without the DICOM preamble.
    NotDicom,
    /// A DICOM file without an image (no Rows): a DICOMDIR, a report.
    NoImage,
    /// An image of a series other than the one asked for (its header not checked further).
    Other {
        series: String,
        description: String,
    },
}

fn open_header(path: &Path) -> Result<DefaultDicomObject, InputError> {
    OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
        .map_err(|e| format_err(path, format!("not a readable DICOM file: {}", chain(&e))))
}

/// Reads the header of one file (up to its pixel data); a file of a series other than `wanted`
/// (when given) is not checked further.
fn scan(path: &Path, wanted: Option<&str>) -> Result<Scanned, InputError> {
    if !has_preamble(path) {
        return Ok(Scanned::NotDicom);
    }
    let obj = open_header(path)?;
    let ts = obj.meta().transfer_syntax().to_string();
    if obj.element_opt(tags::ROWS).ok().flatten().is_none() {
        return Ok(Scanned::NoImage);
    }
    let e = |what: String| format_err(path, what);
    let missing = |tag| e(format!("missing {}", tag_name(tag)));
    let req_u16 = |tag| elem_u16(&obj, tag).map_err(e)?.ok_or_else(|| missing(tag));
    let series = elem_str(&obj, tags::SERIES_INSTANCE_UID)
        .ok_or_else(|| missing(tags::SERIES_INSTANCE_UID))?;
    let description = elem_str(&obj, tags::SERIES_DESCRIPTION).unwrap_or_default();
    if wanted.is_some_and(|w| w != series) {
        return Ok(Scanned::Other {
            series,
            description,
        });
    }
    let samples = elem_u16(&obj, tags::SAMPLES_PER_PIXEL)
        .map_err(e)?
        .unwrap_or(1);
    if samples != 1 {
        return Err(unsupported(
            path,
            format!("{samples} samples per pixel (colour): brickcast reads grey images"),
        ));
    }
    let frames = elem_str(&obj, tags::NUMBER_OF_FRAMES)
        .map(|s| s.parse::<u32>().unwrap_or(0))
        .unwrap_or(1);
    if frames != 1 {
        return Err(unsupported(
            path,
            format!(
                "NumberOfFrames {frames}: brickcast reads series of single-frame files, not \
                 multi-frame objects"
            ),
        ));
    }
    if let Some(pi) = elem_str(&obj, tags::PHOTOMETRIC_INTERPRETATION) {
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
    let bits_stored = elem_u16(&obj, tags::BITS_STORED)
        .map_err(e)?
        .unwrap_or(bits_allocated);
    let high_bit = elem_u16(&obj, tags::HIGH_BIT)
        .map_err(e)?
        .unwrap_or(bits_stored.saturating_sub(1));
    let signed = match elem_u16(&obj, tags::PIXEL_REPRESENTATION).map_err(e)? {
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
    if bits_allocated != 8 && bits_allocated != 16 {
        return Err(unsupported(
            path,
            format!("BitsAllocated {bits_allocated} (brickcast reads 8 and 16)"),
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
    check_syntax(path, &ts)?;
    let floats = |tag, n: usize| -> Result<Vec<f64>, InputError> {
        let v = elem_floats(&obj, tag)
            .map_err(e)?
            .ok_or_else(|| missing(tag))?;
        if v.len() != n || v.iter().any(|x| !x.is_finite()) {
            return Err(e(format!(
                "{} has {} values{}, not {n} finite numbers",
                tag_name(tag),
                v.len(),
                if v.len() == n {
                    " (not all finite)"
                } else {
                    ""
                }
            )));
        }
        Ok(v)
    };
    let position = floats(tags::IMAGE_POSITION_PATIENT, 3)?;
    let orientation = floats(tags::IMAGE_ORIENTATION_PATIENT, 6)?;
    let pixel_spacing = floats(tags::PIXEL_SPACING, 2)?;
    if pixel_spacing.iter().any(|&s| s <= 0.0) {
        return Err(e(format!(
            "PixelSpacing {}\\{} is not positive",
            pixel_spacing[0], pixel_spacing[1]
        )));
    }
    let one = |tag| -> Result<Option<f64>, InputError> {
        match elem_floats(&obj, tag).map_err(e)? {
            None => Ok(None),
            Some(v) if v.len() == 1 && v[0].is_finite() => Ok(Some(v[0])),
            Some(_) => Err(e(format!("{} is not one finite number", tag_name(tag)))),
        }
    };
    let slope = one(tags::RESCALE_SLOPE)?.unwrap_or(1.0);
    let intercept = one(tags::RESCALE_INTERCEPT)?.unwrap_or(0.0);
    if slope == 0.0 {
        return Err(e("RescaleSlope is 0".into()));
    }
    let thickness = one(tags::SLICE_THICKNESS).ok().flatten();
    let between = one(tags::SPACING_BETWEEN_SLICES).ok().flatten();
    Ok(Scanned::Image(Box::new(Slice {
        path: path.to_path_buf(),
        series,
        description,
        rows,
        cols,
        bits_allocated,
        bits_stored,
        high_bit,
        signed,
        position: [position[0], position[1], position[2]],
        orientation: [
            orientation[0],
            orientation[1],
            orientation[2],
            orientation[3],
            orientation[4],
            orientation[5],
        ],
        pixel_spacing: [pixel_spacing[0], pixel_spacing[1]],
        slope,
        intercept,
        thickness,
        between,
    })))
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn unit(path: &Path, v: [f64; 3], what: &str) -> Result<[f64; 3], InputError> {
    let n = dot(v, v).sqrt();
    if n.is_nan() || n <= 1e-6 {
        return Err(format_err(
            path,
            format!("ImageOrientationPatient's {what} is not a direction"),
        ));
    }
    Ok([v[0] / n, v[1] / n, v[2] / n])
}

/// One line listing the series found: UID, description and file count of each.
fn list_series(series: &BTreeMap<String, (String, usize)>) -> String {
    series
        .iter()
        .map(|(uid, (d, n))| {
            let files = if *n == 1 { "file" } else { "files" };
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
fn mm(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// How stored values become output voxels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Output {
    I16,
    U16,
    F32,
}

impl Output {
    fn voxel_type(self) -> VoxelType {
        match self {
            Output::I16 => VoxelType::I16,
            Output::U16 => VoxelType::U16,
            Output::F32 => VoxelType::F32,
        }
    }

    fn holds(self, lo: f64, hi: f64) -> bool {
        match self {
            Output::I16 => lo >= i16::MIN as f64 && hi <= i16::MAX as f64,
            Output::U16 => lo >= 0.0 && hi <= u16::MAX as f64,
            Output::F32 => true,
        }
    }
}

/// The output for a rescaled range, when every slice rescales by integers.
fn integer_output(lo: f64, hi: f64) -> Option<Output> {
    [Output::I16, Output::U16]
        .into_iter()
        .find(|o| o.holds(lo, hi))
}

/// A DICOM series read one file per slice.
pub struct DicomSource {
    meta: VolumeMeta,
    slices: Vec<Slice>,
    output: Output,
    next: usize,
    notes: Vec<String>,
    stored: Vec<i32>,
}

impl DicomSource {
    /// What the reader noted for the user: files it ignored, and why.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// The files, in the order they become z-slices.
    pub fn files(&self) -> Vec<&Path> {
        self.slices.iter().map(|s| s.path.as_path()).collect()
    }
}

/// Decodes the stored values of one file's pixel data into `out` (rows × cols, x fastest).
fn stored_values(s: &Slice, out: &mut Vec<i32>) -> Result<(), InputError> {
    let path = &s.path;
    let obj = dicom_object::open_file(path)
        .map_err(|e| format_err(path, format!("not a readable DICOM file: {}", chain(&e))))?;
    check_syntax(path, obj.meta().transfer_syntax())?;
    let px = obj
        .decode_pixel_data()
        .map_err(|e| format_err(path, format!("pixel data: {}", chain(&e))))?;
    if (px.rows(), px.columns()) != (s.rows as u32, s.cols as u32)
        || px.bits_allocated() != s.bits_allocated
    {
        return Err(format_err(
            path,
            format!(
                "pixel data is {}x{} of {} bits, not the {} its header gave when the series \
                 was scanned",
                px.columns(),
                px.rows(),
                px.bits_allocated(),
                s.layout()
            ),
        ));
    }
    let n = s.rows as usize * s.cols as usize;
    let bytes = s.bits_allocated as usize / 8;
    let data = px.data();
    if data.len() < n * bytes {
        return Err(InputError::Truncated {
            path: path.to_path_buf(),
            expected: (n * bytes) as u64,
            found: data.len() as u64,
        });
    }
    let shift = s.high_bit + 1 - s.bits_stored;
    let bits = s.bits_stored as u32;
    let mask: u32 = if bits >= 32 {
        u32::MAX
    } else {
        (1u32 << bits) - 1
    };
    let sign = 1u32 << (bits - 1);
    out.clear();
    out.reserve(n);
    let value = |raw: u32| -> i32 {
        let v = (raw >> shift) & mask;
        if s.signed && v & sign != 0 {
            v as i32 - (1i64 << bits) as i32
        } else {
            v as i32
        }
    };
    if bytes == 1 {
        out.extend(data[..n].iter().map(|&b| value(b as u32)));
    } else {
        out.extend(
            data[..2 * n]
                .chunks_exact(2)
                .map(|c| value(u16::from_le_bytes([c[0], c[1]]) as u32)),
        );
    }
    Ok(())
}

/// Opens a DICOM series: `path` is a directory holding it, or one of its files (the series of
/// that file, from the files beside it).
pub fn open_dicom(path: &Path, opts: &InputOptions) -> Result<DicomSource, InputError> {
    let (dir, wanted) = if path.is_dir() {
        (path.to_path_buf(), opts.series.clone())
    } else {
        let s = match scan(path, opts.series.as_deref())? {
            Scanned::Image(s) => s,
            Scanned::NotDicom => {
                return Err(format_err(path, "not a DICOM file (no DICM preamble)"))
            }
            Scanned::NoImage => return Err(format_err(path, "DICOM file without an image")),
            Scanned::Other { series, .. } => {
                return Err(format_err(
                    path,
                    format!("belongs to series {series}, not the --series asked for"),
                ))
            }
        };
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let dir = if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir
        };
        (dir, Some(opts.series.clone().unwrap_or(s.series)))
    };
    let io = |source| InputError::Io {
        path: dir.clone(),
        source,
    };
    let mut names = Vec::new();
    for e in std::fs::read_dir(&dir).map_err(io)? {
        let p = e.map_err(io)?.path();
        if p.is_file() {
            names.push(p);
        }
    }
    names.sort();
    let (mut not_dicom, mut no_image) = (0usize, 0usize);
    let mut series: BTreeMap<String, Vec<Slice>> = BTreeMap::new();
    // Every series seen: description and file count.
    let mut seen: BTreeMap<String, (String, usize)> = BTreeMap::new();
    for p in &names {
        match scan(p, wanted.as_deref())? {
            Scanned::Image(s) => {
                let e = seen
                    .entry(s.series.clone())
                    .or_insert((s.description.clone(), 0));
                e.1 += 1;
                series.entry(s.series.clone()).or_default().push(*s);
            }
            Scanned::Other {
                series,
                description,
            } => seen.entry(series).or_insert((description, 0)).1 += 1,
            Scanned::NotDicom => not_dicom += 1,
            Scanned::NoImage => no_image += 1,
        }
    }
    if seen.is_empty() {
        return Err(format_err(&dir, "holds no DICOM image files"));
    }
    let slices = match &wanted {
        Some(uid) => match series.remove(uid) {
            Some(s) => s,
            None => {
                return Err(format_err(
                    &dir,
                    format!("holds no series {uid}; it holds {}", list_series(&seen)),
                ))
            }
        },
        None if series.len() == 1 => series.pop_first().map(|(_, s)| s).unwrap_or_default(),
        None => {
            return Err(format_err(
                &dir,
                format!(
                    "holds {} series; pick one with --series UID: {}",
                    seen.len(),
                    list_series(&seen)
                ),
            ))
        }
    };
    let mut notes = Vec::new();
    if not_dicom > 0 {
        notes.push(format!(
            "{}: ignored {not_dicom} non-DICOM file{}",
            dir.display(),
            if not_dicom == 1 { "" } else { "s" }
        ));
    }
    if no_image > 0 {
        notes.push(format!(
            "{}: ignored {no_image} DICOM file{} without an image (DICOMDIR, reports)",
            dir.display(),
            if no_image == 1 { "" } else { "s" }
        ));
    }
    let others = seen.len().saturating_sub(1);
    if others > 0 {
        notes.push(format!("{}: ignored {others} other series", dir.display()));
    }
    build(slices, opts, notes)
}

/// Sorts and checks the slices of one series, and chooses the output type.
fn build(
    mut slices: Vec<Slice>,
    opts: &InputOptions,
    notes: Vec<String>,
) -> Result<DicomSource, InputError> {
    if slices.len() as u64 > MAX_DIM {
        return Err(InputError::Geometry {
            path: slices[0].path.clone(),
            source: GeometryError::TooLarge(slices.len() as u64),
        });
    }
    let f = slices[0].clone();
    for s in &slices[1..] {
        if (
            s.rows,
            s.cols,
            s.bits_allocated,
            s.bits_stored,
            s.high_bit,
            s.signed,
        ) != (
            f.rows,
            f.cols,
            f.bits_allocated,
            f.bits_stored,
            f.high_bit,
            f.signed,
        ) {
            return Err(format_err(
                &s.path,
                format!(
                    "{}, but {} has {}: every slice must have the same size and type",
                    s.layout(),
                    f.path.display(),
                    f.layout()
                ),
            ));
        }
        if s.orientation
            .iter()
            .zip(&f.orientation)
            .any(|(a, b)| (a - b).abs() > 1e-4)
        {
            return Err(format_err(
                &s.path,
                format!(
                    "ImageOrientationPatient differs from {}'s: the slices are not parallel",
                    f.path.display()
                ),
            ));
        }
        let ds = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
        if ds(s.pixel_spacing, f.pixel_spacing) > 1e-4 * f.pixel_spacing[0].max(f.pixel_spacing[1])
        {
            return Err(format_err(
                &s.path,
                format!(
                    "PixelSpacing {}\\{} differs from {}'s {}\\{}",
                    mm(s.pixel_spacing[0]),
                    mm(s.pixel_spacing[1]),
                    f.path.display(),
                    mm(f.pixel_spacing[0]),
                    mm(f.pixel_spacing[1])
                ),
            ));
        }
    }
    let o = f.orientation;
    let row = unit(&f.path, [o[0], o[1], o[2]], "row direction")?;
    let col = unit(&f.path, [o[3], o[4], o[5]], "column direction")?;
    let normal = unit(&f.path, cross(row, col), "normal (row × column)")?;
    slices.sort_by(|a, b| {
        dot(a.position, normal)
            .total_cmp(&dot(b.position, normal))
            .then_with(|| a.path.cmp(&b.path))
    });
    let first = &slices[0];
    // In-plane shifts (a tilted gantry) would shear the volume: refuse them.
    let shift_tol = GAP_TOLERANCE_MM.max(0.01 * first.pixel_spacing[0].min(first.pixel_spacing[1]));
    for s in &slices[1..] {
        let d = sub(s.position, first.position);
        let (u, v) = (dot(d, row), dot(d, col));
        if u.abs() > shift_tol || v.abs() > shift_tol {
            return Err(format_err(
                &s.path,
                format!(
                    "ImagePositionPatient is shifted {} mm along the rows and {} mm along the \
                     columns from {}: the slices do not stack (tilted gantry?)",
                    mm(u),
                    mm(v),
                    first.path.display()
                ),
            ));
        }
    }
    let d: Vec<f64> = slices.iter().map(|s| dot(s.position, normal)).collect();
    let n = slices.len();
    let dz = if n == 1 {
        first
            .between
            .or(first.thickness)
            .filter(|v| v.is_finite() && *v > 0.0)
            .or(opts.raw.spacing.map(|s| s[2]))
            .unwrap_or(1.0)
    } else {
        let gaps: Vec<f64> = d.windows(2).map(|w| w[1] - w[0]).collect();
        for (i, &gap) in gaps.iter().enumerate() {
            if gap <= GAP_TOLERANCE_MM {
                return Err(format_err(
                    &slices[i + 1].path,
                    format!(
                        "at the same position as {} ({} mm along the normal): one series holds \
                         one slice per position",
                        slices[i].path.display(),
                        mm(d[i + 1])
                    ),
                ));
            }
        }
        // Gaps are checked against the median gap, so the message names the odd one out.
        let mut sorted = gaps.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let tol = GAP_TOLERANCE_MM.max(GAP_TOLERANCE_REL * median);
        for (i, &gap) in gaps.iter().enumerate() {
            if (gap - median).abs() > tol {
                return Err(format_err(
                    &slices[i + 1].path,
                    format!(
                        "uneven slice spacing: gap of {} mm from {}, but the median gap is {} mm \
                         (tolerance {} mm); brickcast needs evenly spaced slices",
                        mm(gap),
                        slices[i].path.display(),
                        mm(median),
                        mm(tol)
                    ),
                ));
            }
        }
        // Every gap is within the tolerance: the spacing is their mean.
        (d[n - 1] - d[0]) / (n - 1) as f64
    };
    let spacing = [first.pixel_spacing[1], first.pixel_spacing[0], dz];
    if spacing.iter().any(|v| !v.is_finite() || *v <= 0.0) {
        return Err(InputError::Geometry {
            path: first.path.clone(),
            source: GeometryError::Spacing(spacing[0], spacing[1], spacing[2]),
        });
    }
    // The output type: declared ranges first, a pass over the pixels only when they do not fit.
    let mut stored = Vec::new();
    let output = if slices.iter().all(Slice::integer_rescale) {
        let declared = slices
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
                let (lo, hi) = s.stored_range();
                let (l, h) = s.rescaled(lo, hi);
                (a.min(l), b.max(h))
            });
        match integer_output(declared.0, declared.1) {
            Some(o) => o,
            None => {
                let mut actual = (f64::INFINITY, f64::NEG_INFINITY);
                for s in &slices {
                    stored_values(s, &mut stored)?;
                    let lo = stored.iter().copied().min().unwrap_or(0) as f64;
                    let hi = stored.iter().copied().max().unwrap_or(0) as f64;
                    let (l, h) = s.rescaled(lo, hi);
                    actual = (actual.0.min(l), actual.1.max(h));
                }
                integer_output(actual.0, actual.1).unwrap_or(Output::F32)
            }
        }
    } else {
        Output::F32
    };
    let meta = VolumeMeta {
        dims: [first.cols as u64, first.rows as u64, n as u64],
        voxel_type: output.voxel_type(),
        spacing,
        origin: first.position,
    };
    Ok(DicomSource {
        meta,
        slices,
        output,
        next: 0,
        notes,
        stored,
    })
}

impl VolumeSource for DicomSource {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let Some(s) = self.slices.get(self.next) else {
            let last = self
                .slices
                .last()
                .map(|s| s.path.clone())
                .unwrap_or_default();
            return Err(format_err(&last, "read past the last slice"));
        };
        stored_values(s, &mut self.stored)?;
        let (m, b) = (s.slope, s.intercept);
        match self.output {
            Output::I16 | Output::U16 => {
                let ty = self.output;
                for (out, &v) in buf.chunks_exact_mut(2).zip(&self.stored) {
                    let r = m * v as f64 + b;
                    if !ty.holds(r, r) {
                        // Only a file changed since the range pass can get here.
                        return Err(format_err(
                            &s.path,
                            format!("rescaled value {r} does not fit the series' output type"),
                        ));
                    }
                    let bytes = if ty == Output::I16 {
                        (r as i16).to_le_bytes()
                    } else {
                        (r as u16).to_le_bytes()
                    };
                    out.copy_from_slice(&bytes);
                }
            }
            Output::F32 => {
                for (out, &v) in buf.chunks_exact_mut(4).zip(&self.stored) {
                    out.copy_from_slice(&((m * v as f64 + b) as f32).to_le_bytes());
                }
            }
        }
        self.next += 1;
        Ok(())
    }
}
