//! DICOM input through dicom-rs: a directory holding one series of grey images (CT, MR, PET,
//! RT dose…) — single-frame files, one z-slice each, in any order, or multi-frame files whose
//! frames are the slices.
//!
//! [`open_dicom`] reads the header of every file first (up to the pixel data, never the
//! pixels), then decodes the pixel data one frame at a time as the slices are read (a file is
//! held open only while its frames are read).
//!
//! **What is skipped, and counted in [`DicomSource::notes`]:** files without the DICOM preamble
//! (`DICM` at byte 128); DICOM files without an image (no Rows: a DICOMDIR, reports, RT plans,
//! structure sets); DICOM files whose header does not read but whose file meta group names a
//! storage class without images (a truncated RT plan). A file of an image class that does not
//! read — a truncated image of the series — is an error naming it.
//!
//! **Series.** A directory with several series is refused with a message listing them (UID,
//! description, file count) unless [`InputOptions::series`] picks one; then the files of the
//! other series are not checked beyond their SeriesInstanceUID. Images without
//! SeriesInstanceUID form one series of their own, listed as `(no SeriesInstanceUID)`
//! (picked with `--series ""`).
//!
//! **Geometry.** Each slice's position is ImagePositionPatient, its orientation
//! ImageOrientationPatient, its pixel spacing PixelSpacing — for a multi-frame image, per
//! frame: from the frame's item of PerFrameFunctionalGroupsSequence, else from
//! SharedFunctionalGroupsSequence (PlanePositionSequence, PlaneOrientationSequence,
//! PixelMeasuresSequence), else from the file; RT dose frames lie at GridFrameOffsetVector
//! along the normal from ImagePositionPatient (or, when its first value is not 0, at those z
//! coordinates, axial grids only).
//! * Slices are sorted by their position along the slice normal (row direction × column
//!   direction). Slice spacing is the mean distance between neighbours, from those positions
//!   (not SliceThickness); a gap differing from the median gap by more than 1% or 0.01 mm,
//!   whichever is larger, is refused with a message giving it, as are slices at one position
//!   (an enhanced MR with several time points or echoes among its frames), slices that are not
//!   parallel, of another pixel spacing, or shifted within their plane (gantry tilt).
//! * A series of several slices needs all three tags on every slice (else a refusal naming
//!   the tag and the file). A single image may lack them (secondary captures): origin 0,
//!   axial, pixel spacing 1 (or the raw options' spacing), each default noted; its slice
//!   spacing is SpacingBetweenSlices, else SliceThickness, else the raw options', else 1.
//! * Voxel x runs along a row (the column index), y down the columns (the row index), z along
//!   the normal. Spacing x,y come from PixelSpacing, which DICOM gives as (row spacing, column
//!   spacing), i.e. (y, x). The origin is the first slice's ImagePositionPatient; the
//!   orientation itself is not kept (a brickcast store has no direction matrix).
//!
//! **Values.** Stored values (BitsStored bits below HighBit, signed when PixelRepresentation
//! is 1) become output values through the Modality LUT Sequence (0028,3000) when present — value
//! `v` maps to entry `v − first` of LUTData, clamped to the first and last entries — else
//! through RescaleSlope and RescaleIntercept (default 1 and 0; per frame from
//! PixelValueTransformationSequence). DoseGridScaling is not applied (noted). The output type
//! is the first of **i16**, **u16** that holds every output value exactly — every map integer
//! (a LUT always is), and the output range (from BitsStored through the map, or when that
//! range does not fit, from a first pass over the pixels) inside the type — else **f32**
//! (slope × value + intercept, computed in f64, rounded to f32). CT in Hounsfield units is
//! i16; a 16-bit LUT whose entries pass 32767 is u16. An output range past f32 (a RescaleSlope
//! of 1e300) is refused rather than written as infinity.
//!
//! **Pixel data.** BitsAllocated 8, 16 or 32 (32 uncompressed or RLE only: RT dose), one
//! sample per pixel, MONOCHROME1/2 (colour and 1-bit segmentations are refused). Transfer
//! syntaxes: the uncompressed ones (implicit and explicit VR little endian, explicit VR big
//! endian, deflated); RLE Lossless (decoded here); JPEG baseline, 8-bit JPEG extended and JPEG
//! lossless (through `jpeg-decoder`); JPEG 2000 lossless and lossy (through `openjp2`, a Rust
//! port of OpenJPEG; lossy frames are the decoder's values, OpenJPEG's own). Refused with the
//! syntax's name and a reason: 12-bit JPEG extended (no maintained pure-Rust decoder reads
//! 12-bit DCT JPEG), JPEG-LS (dicom-rs decodes it only through CharLS, C++ built with cmake),
//! JPEG XL, JPIP and video. Several frames in one fragment sequence are found through the
//! Basic Offset Table (or one fragment per frame); without either they are refused.
//!
//! **Hostile files.** No allocation is sized from the file beyond its length and the declared
//! shape: NumberOfFrames is bounded by what the file can hold, and every compressed frame is
//! checked before a decoder sees it — the RLE header (1 to 15 segments, one per byte of a
//! sample, offsets increasing inside the fragment, each segment decoding to rows × cols
//! bytes), the JPEG frame header (SOF: size, components, precision), the JPEG 2000 image
//! header (SIZ: size, components, precision, tile size). A panic inside dicom-rs (reading a
//! file, decoding a frame) is caught at the call and becomes a one-line error. Every element
//! length, in sequences and items too, is walked against the file before dicom-rs reserves it
//! (`lengths.rs`); a deflated data set is walked as it inflates, against at most 1 GiB
//! inflated, so a deflate bomb is refused before it is inflated into memory.

mod codestream;
mod element;
mod frames;
mod header;
mod lengths;
mod message;
mod pixels;
mod series;
mod syntax;
mod values;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use brickcast_store::{InputError, VolumeMeta, VolumeSource};

use crate::InputOptions;
use header::{scan, Scanned};
use message::{count, format_err, list_series};
use pixels::FrameReader;
use series::{build, Slice};
use values::Output;

/// Largest relative deviation of a gap from the mean gap accepted as even.
pub const GAP_TOLERANCE_REL: f64 = 0.01;
/// Smallest absolute deviation (mm) of a gap from the mean gap refused as uneven.
pub const GAP_TOLERANCE_MM: f64 = 0.01;

/// A DICOM series read one frame per slice.
pub struct DicomSource {
    meta: VolumeMeta,
    slices: Vec<Slice>,
    output: Output,
    next: usize,
    notes: Vec<String>,
    reader: FrameReader,
    stored: Vec<i64>,
}

impl DicomSource {
    /// What the reader noted for the user: files it ignored and why, geometry it defaulted,
    /// scaling it did not apply.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// The files, in the order they become z-slices (a multi-frame file once per frame).
    pub fn files(&self) -> Vec<&Path> {
        self.slices.iter().map(|s| s.path()).collect()
    }

    /// The series' Modality (0008,0060) — `CT`, `MR`, … — as its first slice's file gives
    /// it; `None` when that file has none.
    pub fn modality(&self) -> Option<&str> {
        self.slices
            .first()
            .map(|s| s.file.modality.as_str())
            .filter(|m| !m.is_empty())
    }
}

/// The Modality (0008,0060) of the DICOM series at `path` (a directory or one of its files),
/// read from the header of one image file of the series `opts` chooses (for a directory, the
/// first such file by name): cheap, for the automatic range's hints
/// (`brickcast_request::RangeHints`). `None` when no file says or none is readable.
pub fn dicom_modality(path: &Path, opts: &InputOptions) -> Option<String> {
    let wanted = opts.series.as_deref();
    let pick = |p: &Path| match scan(p, wanted) {
        Ok(Scanned::Image(f, _)) => Some(f.modality.clone()),
        _ => None,
    };
    let found = if path.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        files.sort();
        files.iter().find_map(|p| pick(p))
    } else {
        pick(path)
    };
    found.filter(|m| !m.is_empty())
}

/// What the files of a directory hold, for the chosen series.
#[derive(Default)]
struct Survey {
    slices: BTreeMap<String, Vec<Slice>>,
    /// Every series seen: description and file count.
    seen: BTreeMap<String, (String, usize)>,
    not_dicom: usize,
    no_image: usize,
    unreadable: usize,
    notes: BTreeMap<String, Vec<String>>,
}

impl Survey {
    fn add(&mut self, scanned: Scanned) {
        match scanned {
            Scanned::Image(file, planes) => {
                let uid = file.series.clone();
                let e = self
                    .seen
                    .entry(uid.clone())
                    .or_insert((file.description.clone(), 0));
                e.1 += 1;
                self.notes
                    .entry(uid.clone())
                    .or_default()
                    .extend(file.notes.iter().cloned());
                let file = Arc::new(*file);
                let list = self.slices.entry(uid).or_default();
                list.extend(planes.into_iter().map(|plane| Slice {
                    file: file.clone(),
                    plane,
                }));
            }
            Scanned::Other {
                series,
                description,
            } => self.seen.entry(series).or_insert((description, 0)).1 += 1,
            Scanned::NotDicom => self.not_dicom += 1,
            Scanned::NoImage => self.no_image += 1,
            Scanned::Unreadable(_) => self.unreadable += 1,
        }
    }
}

/// Opens a DICOM series: `path` is a directory holding it, or one of its files (the series of
/// that file, from the files beside it).
pub fn open_dicom(path: &Path, opts: &InputOptions) -> Result<DicomSource, InputError> {
    let (dir, wanted) = if path.is_dir() {
        (path.to_path_buf(), opts.series.clone())
    } else {
        let uid = match scan(path, opts.series.as_deref())? {
            Scanned::Image(f, _) => f.series.clone(),
            Scanned::NotDicom => {
                return Err(format_err(path, "not a DICOM file (no DICM preamble)"))
            }
            Scanned::NoImage => return Err(format_err(path, "DICOM file without an image")),
            Scanned::Unreadable(err) => return Err(*err),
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
        (dir, Some(opts.series.clone().unwrap_or(uid)))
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
    let mut survey = Survey::default();
    for p in &names {
        survey.add(scan(p, wanted.as_deref())?);
    }
    let Survey {
        mut slices,
        seen,
        not_dicom,
        no_image,
        unreadable,
        notes: mut file_notes,
    } = survey;
    if seen.is_empty() {
        return Err(format_err(&dir, "holds no DICOM image files"));
    }
    let (uid, slices) = match &wanted {
        Some(uid) => match slices.remove_entry(uid) {
            Some(s) => s,
            None => {
                return Err(format_err(
                    &dir,
                    format!("holds no series {uid}; it holds {}", list_series(&seen)),
                ))
            }
        },
        None if slices.len() == 1 && seen.len() == 1 => slices.pop_first().unwrap_or_default(),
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
    let d = dir.display();
    let mut notes = Vec::new();
    if not_dicom > 0 {
        notes.push(format!(
            "{d}: ignored {}",
            count(not_dicom, "non-DICOM file")
        ));
    }
    if no_image > 0 {
        notes.push(format!(
            "{d}: ignored {} without an image (DICOMDIR, reports, plans)",
            count(no_image, "DICOM file")
        ));
    }
    if unreadable > 0 {
        notes.push(format!(
            "{d}: ignored {} of a class without images that do not read (truncated?)",
            count(unreadable, "DICOM file")
        ));
    }
    let others = seen.len().saturating_sub(1);
    if others > 0 {
        notes.push(format!("{d}: ignored {others} other series"));
    }
    notes.extend(file_notes.remove(&uid).unwrap_or_default());
    let mut reader = FrameReader::default();
    let built = build(slices, opts, &mut notes, &mut reader)?;
    Ok(DicomSource {
        meta: built.meta,
        slices: built.slices,
        output: built.output,
        next: 0,
        notes,
        reader,
        stored: Vec::new(),
    })
}

impl VolumeSource for DicomSource {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }

    fn notes(&self) -> &[String] {
        &self.notes
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let Some(s) = self.slices.get(self.next) else {
            let last = self
                .slices
                .last()
                .map(|s| s.path().to_path_buf())
                .unwrap_or_default();
            return Err(format_err(&last, "read past the last slice"));
        };
        self.reader.stored_values(s, &mut self.stored)?;
        let size = self.output.voxel_type().size();
        for (out, &v) in buf.chunks_exact_mut(size).zip(&self.stored) {
            let r = s.plane.map.apply(v);
            if !self.output.write(r, out) {
                // Only a file changed since the range pass can get here.
                return Err(s.err(format!(
                    "output value {r} does not fit the series' output type"
                )));
            }
        }
        self.next += 1;
        Ok(())
    }
}
