//! Every input volume brickcast reads, behind one [`open`].
//!
//! The store crate reads the formats with a simple header (headerless raw, NRRD, NIfTI-1,
//! MetaImage; [`brickcast_store::input`]). This crate adds the formats that need a heavy
//! dependency or a directory of files — OME-Zarr and plain Zarr arrays, TIFF (multi-page,
//! BigTIFF, OME-TIFF, or a stack of single-slice files), DICOM series — so the store crate
//! stays narrow. Each becomes a [`VolumeSource`] that streams z-slices in order: conversion
//! holds a slab, never the volume.
//!
//! [`detect`] decides what a path is from its name and, for directories, what it holds;
//! [`open`] opens it with the [`InputOptions`] that apply to it. Errors are
//! [`InputError`]s: one line naming the file and what is wrong.

use std::path::Path;

pub mod bcindex;
pub mod dicom;
pub mod export;
mod in_place;
pub mod in_place_channels;
pub mod tiff;
pub mod zarr;

pub use brickcast_store::input::{ByteOrder, RawOptions};
pub use brickcast_store::{InputError, VolumeMeta, VolumeSource};
pub use in_place::{
    build_index, index_bricks, is_in_place, open_channel_in_place, Channels, InPlaceError,
    IndexReport, OpenOptions, INDEX_CHUNK_CACHE, RANGE_SCAN_BYTES,
};
pub use in_place_channels::open_in_place;
pub use zarr::{InPlaceOptions, ZarrBricks};

/// What an input path is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputKind {
    /// Headerless raw voxels (needs `--dims` and `--dtype`).
    Raw,
    /// NRRD (`.nrrd`, `.nhdr`).
    Nrrd,
    /// NIfTI-1 (`.nii`, `.nii.gz`).
    Nifti,
    /// MetaImage (`.mhd`, `.mha`).
    MetaImage,
    /// A Zarr array or an OME-Zarr image (a directory holding `.zarray`/`.zattrs`/`.zgroup`
    /// or `zarr.json`).
    Zarr,
    /// One TIFF file: multi-page TIFF, BigTIFF or OME-TIFF (`.tif`, `.tiff`).
    Tiff,
    /// A stack of single-slice TIFF files: a directory of them, or a glob pattern.
    TiffStack,
    /// A directory holding one DICOM series.
    Dicom,
}

/// Options of every input format; each format reads the ones that apply to it and ignores
/// the rest.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InputOptions {
    /// Dimensions, type, spacing and byte order of a headerless raw input; `spacing` also
    /// gives the spacing of inputs without one (plain Zarr arrays, TIFF without OME-XML).
    pub raw: RawOptions,
    /// The multiscale level of an OME-Zarr image (0, the default, is the finest).
    pub zarr_level: u32,
    /// The channel of an array with a channel axis (default 0).
    pub channel: Option<u64>,
    /// Several channels of an OME-Zarr image read in place, as one image of several
    /// channels (`crate::in_place_channels`); other inputs refuse it where they are opened.
    pub channels: Option<Channels>,
    /// The time point of an array with a time axis (default 0).
    pub time: Option<u64>,
    /// The DICOM series to read when a directory holds several (its SeriesInstanceUID).
    pub series: Option<String>,
}

impl From<RawOptions> for InputOptions {
    fn from(raw: RawOptions) -> Self {
        InputOptions {
            raw,
            ..InputOptions::default()
        }
    }
}

/// Whether a path names a glob pattern of files rather than one file.
fn is_glob(path: &Path) -> bool {
    path.to_string_lossy().contains(['*', '?', '['])
}

/// Decides what `path` is: by its name for files, by what it holds for directories. `None`
/// for a directory that holds no recognised input.
pub fn detect(path: &Path) -> Option<InputKind> {
    if is_glob(path) && !path.exists() {
        return Some(InputKind::TiffStack);
    }
    if path.is_dir() {
        return detect_dir(path);
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if name.ends_with(".tif") || name.ends_with(".tiff") || name.ends_with(".btf") {
        return Some(InputKind::Tiff);
    }
    if name.ends_with(".dcm") || has_dicom_preamble(path) {
        return Some(InputKind::Dicom);
    }
    Some(match brickcast_store::input::InputFormat::from_path(path) {
        brickcast_store::input::InputFormat::Raw => InputKind::Raw,
        brickcast_store::input::InputFormat::Nrrd => InputKind::Nrrd,
        brickcast_store::input::InputFormat::Nifti => InputKind::Nifti,
        brickcast_store::input::InputFormat::MetaImage => InputKind::MetaImage,
    })
}

fn detect_dir(dir: &Path) -> Option<InputKind> {
    let has = |n: &str| dir.join(n).exists();
    if has("zarr.json") || has(".zarray") || has(".zgroup") || has(".zattrs") {
        return Some(InputKind::Zarr);
    }
    let entries = std::fs::read_dir(dir).ok()?;
    let (mut tiffs, mut others) = (0usize, 0usize);
    for e in entries.flatten().take(4096) {
        let p = e.path();
        if !p.is_file() {
            continue;
        }
        let n = p
            .file_name()
            .map(|n| n.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if n.ends_with(".tif") || n.ends_with(".tiff") {
            tiffs += 1;
        } else if n.ends_with(".dcm") || has_dicom_preamble(&p) {
            return Some(InputKind::Dicom);
        } else {
            others += 1;
        }
    }
    let _ = others;
    (tiffs > 0).then_some(InputKind::TiffStack)
}

/// Whether a file starts with DICOM's 128-byte preamble and `DICM`.
fn has_dicom_preamble(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 132];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head[128..] == b"DICM"
}

/// Whether `path` should be read as an input volume rather than opened as a store: a
/// directory or glob of a recognised input, a recognised volume extension, or raw options
/// given — and, for a file, no store magic.
pub fn is_volume_input(path: &Path, opts: &InputOptions) -> bool {
    if path.is_dir() || (is_glob(path) && !path.exists()) {
        return true;
    }
    let mut magic = [0u8; 8];
    let has_magic = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic))
        .is_ok()
        && magic == brickcast_store::MAGIC;
    !has_magic
        && (detect(path) != Some(InputKind::Raw)
            || opts.raw.dims.is_some()
            || opts.raw.voxel_type.is_some())
}

/// Opens an input volume of any supported kind as a slice stream.
pub fn open(path: &Path, opts: &InputOptions) -> Result<Box<dyn VolumeSource + Send>, InputError> {
    use brickcast_store::input;
    match detect(path) {
        None => Err(InputError::Format {
            path: path.to_path_buf(),
            what: "directory holds no Zarr array, TIFF slices or DICOM files".into(),
        }),
        Some(InputKind::Raw) => Ok(Box::new(input::open_raw(path, &opts.raw)?)),
        Some(InputKind::Nrrd) => Ok(Box::new(input::open_nrrd(path, &header_options(opts))?)),
        Some(InputKind::Nifti) => Ok(Box::new(input::open_nifti(path, &header_options(opts))?)),
        Some(InputKind::MetaImage) => Ok(Box::new(input::open_metaimage(
            path,
            &header_options(opts),
        )?)),
        Some(InputKind::Tiff) => Ok(Box::new(tiff::open_tiff(path, opts)?)),
        Some(InputKind::TiffStack) => Ok(Box::new(tiff::open_tiff_stack(path, opts)?)),
        Some(InputKind::Dicom) => Ok(Box::new(dicom::open_dicom(path, opts)?)),
        Some(InputKind::Zarr) => Ok(Box::new(zarr::open_zarr(path, opts)?)),
    }
}

/// What a file with a header takes from the options: the time point, and `--dtype f32` as
/// accepting rounding to f32 ([`brickcast_store::sample`]).
pub fn header_options(opts: &InputOptions) -> brickcast_store::input::HeaderOptions {
    let mut h = brickcast_store::input::HeaderOptions::from_raw(&opts.raw);
    h.time = opts.time;
    h
}

/// [`open`], with the notes the reader made for the user (files of a DICOM directory it
/// ignored, a rotation it did not apply), for the caller to print: the library prints nothing.
pub fn open_noted(
    path: &Path,
    opts: &InputOptions,
) -> Result<(Box<dyn VolumeSource + Send>, Vec<String>), InputError> {
    let source = open(path, opts)?;
    let notes = source.notes().to_vec();
    Ok((source, notes))
}
