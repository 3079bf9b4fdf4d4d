//! Input volumes for conversion: headerless raw, NRRD, NIfTI-1 and MetaImage.
//!
//! Every format becomes a [`VolumeSource`] that streams z-slices in order, so conversion holds
//! only a slab in memory. [`open`] picks the format from the file name.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::error::{excerpt, InputError};
use crate::source::{VolumeMeta, VolumeSource};
use crate::voxel::VoxelType;

mod metaimage;
mod nifti;
mod nrrd;
mod stream;
pub use metaimage::open_metaimage;
pub use nifti::open_nifti;
pub use nrrd::open_nrrd;
use stream::Encoding;
pub use stream::StreamSource;

/// Byte order of voxel data in an input file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ByteOrder {
    #[default]
    Little,
    Big,
}

impl std::str::FromStr for ByteOrder {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "little" | "le" => Ok(ByteOrder::Little),
            "big" | "be" => Ok(ByteOrder::Big),
            o => Err(format!("unknown byte order `{o}` (expected little or big)")),
        }
    }
}

/// What a headerless raw file needs to be read (ignored for formats with a header).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawOptions {
    pub dims: Option<[u64; 3]>,
    pub voxel_type: Option<VoxelType>,
    pub spacing: Option<[f64; 3]>,
    pub byte_order: ByteOrder,
}

/// The input formats [`open`] recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputFormat {
    Raw,
    Nrrd,
    Nifti,
    MetaImage,
}

impl InputFormat {
    /// Guesses the format from the file name: `.nrrd`/`.nhdr`, `.nii`/`.nii.gz`,
    /// `.mhd`/`.mha`; anything else is raw.
    pub fn from_path(path: &Path) -> InputFormat {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
            InputFormat::Nrrd
        } else if name.ends_with(".nii") || name.ends_with(".nii.gz") {
            InputFormat::Nifti
        } else if name.ends_with(".mhd") || name.ends_with(".mha") {
            InputFormat::MetaImage
        } else {
            InputFormat::Raw
        }
    }
}

/// Opens an input volume of any supported format as a slice stream.
pub fn open(path: &Path, raw: &RawOptions) -> Result<Box<dyn VolumeSource + Send>, InputError> {
    match InputFormat::from_path(path) {
        InputFormat::Raw => Ok(Box::new(open_raw(path, raw)?)),
        InputFormat::Nrrd => Ok(Box::new(open_nrrd(path)?)),
        InputFormat::Nifti => Ok(Box::new(open_nifti(path)?)),
        InputFormat::MetaImage => Ok(Box::new(open_metaimage(path)?)),
    }
}

/// Opens a headerless raw file; `--dims` and `--dtype` are required and the file size must
/// match them exactly.
pub fn open_raw(path: &Path, raw: &RawOptions) -> Result<StreamSource, InputError> {
    let need = |what: &str| InputError::Format {
        path: path.to_path_buf(),
        what: format!("headerless raw input needs {what}"),
    };
    // A directory is reported as one before the options it would need.
    stream::open_file(path)?;
    let dims = raw.dims.ok_or_else(|| need("--dims X,Y,Z"))?;
    let ty = raw
        .voxel_type
        .ok_or_else(|| need("--dtype u8|u16|i16|f32"))?;
    let meta = VolumeMeta {
        dims,
        voxel_type: ty,
        spacing: raw.spacing.unwrap_or([1.0; 3]),
        origin: [0.0; 3],
    };
    StreamSource::open(path, 0, Encoding::Plain, 0, meta, raw.byte_order)
}

// ---- shared by the header formats ----

/// How the voxel bytes of a data file are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Compression {
    None,
    Gzip,
    Zlib,
}

/// Bytes to skip before the voxels, after `offset` (and after decompression when compressed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Skip {
    Bytes(u64),
    /// The voxels are the last bytes of the file (uncompressed only).
    AtEnd,
}

pub(crate) fn format_err(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Format {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

pub(crate) fn unsupported(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Unsupported {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

pub(crate) fn io_err(path: &Path) -> impl Fn(io::Error) -> InputError + '_ {
    move |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Resolves a data file named in the header `header` relative to the header's directory, and
/// checks it exists (the error names both files).
pub(crate) fn resolve_data_file(header: &Path, name: &str) -> Result<PathBuf, InputError> {
    let rel = Path::new(name);
    let data = if rel.is_absolute() {
        rel.to_path_buf()
    } else {
        header.parent().unwrap_or(Path::new("")).join(rel)
    };
    match std::fs::metadata(&data) {
        Ok(m) if m.is_file() => Ok(data),
        Ok(_) => Err(format_err(
            header,
            format!(
                "data file `{}` ({}) is not a file",
                excerpt(name),
                excerpt(&data.to_string_lossy())
            ),
        )),
        Err(e) => Err(format_err(
            header,
            format!(
                "data file `{}` ({}): {e}",
                excerpt(name),
                excerpt(&data.to_string_lossy())
            ),
        )),
    }
}

/// Opens the voxel stream of a header format: `data` holds the voxels of `meta` after `offset`
/// bytes plus `skip`. Geometry errors name `header`, data errors name `data`.
pub(crate) fn open_data(
    header: &Path,
    data: &Path,
    offset: u64,
    skip: Skip,
    compression: Compression,
    meta: VolumeMeta,
    order: ByteOrder,
) -> Result<StreamSource, InputError> {
    let expected = stream::check_dims(header, meta.dims, meta.voxel_type)?;
    stream::check_spacing(header, meta.spacing)?;
    let encoding = match compression {
        Compression::None => Encoding::Plain,
        Compression::Gzip => Encoding::Gzip,
        Compression::Zlib => Encoding::Zlib,
    };
    match (encoding, skip) {
        (Encoding::Plain, Skip::Bytes(n)) => {
            let start = offset
                .checked_add(n)
                .ok_or_else(|| format_err(data, "data offset overflows"))?;
            StreamSource::open(data, start, encoding, 0, meta, order)
        }
        (Encoding::Plain, Skip::AtEnd) => {
            let (_, len) = stream::open_file(data)?;
            let have = len.saturating_sub(offset);
            if have < expected {
                return Err(InputError::Truncated {
                    path: data.to_path_buf(),
                    expected,
                    found: have,
                });
            }
            StreamSource::open(data, len - expected, encoding, 0, meta, order)
        }
        (_, Skip::AtEnd) => Err(format_err(
            data,
            "a skip of -1 (data at the end of the file) is only valid for uncompressed data",
        )),
        (_, Skip::Bytes(n)) => StreamSource::open(data, offset, encoding, n, meta, order),
    }
}

/// Largest text header read before giving up (a binary file with a header extension).
const MAX_HEADER_BYTES: u64 = 1 << 20;

/// Reads a text header line by line, tracking the byte offset after each line.
pub(crate) struct HeaderLines<'a> {
    path: &'a Path,
    reader: BufReader<File>,
    pos: u64,
    buf: Vec<u8>,
}

impl<'a> HeaderLines<'a> {
    pub(crate) fn open(path: &'a Path) -> Result<HeaderLines<'a>, InputError> {
        let (file, _) = stream::open_file(path)?;
        Ok(HeaderLines {
            path,
            reader: BufReader::new(file),
            pos: 0,
            buf: Vec::new(),
        })
    }

    /// Byte offset just after the last line returned.
    pub(crate) fn pos(&self) -> u64 {
        self.pos
    }

    /// The next line without its terminator (`\n` or `\r\n`), or `None` at end of file.
    pub(crate) fn next_line(&mut self) -> Result<Option<String>, InputError> {
        self.buf.clear();
        let limit = MAX_HEADER_BYTES.saturating_sub(self.pos) + 1;
        let n = (&mut self.reader)
            .take(limit)
            .read_until(b'\n', &mut self.buf)
            .map_err(io_err(self.path))?;
        if n == 0 {
            return Ok(None);
        }
        self.pos += n as u64;
        if self.pos > MAX_HEADER_BYTES {
            return Err(format_err(
                self.path,
                format!("no end of the text header within its first {MAX_HEADER_BYTES} bytes"),
            ));
        }
        let mut line = &self.buf[..];
        if line.last() == Some(&b'\n') {
            line = &line[..line.len() - 1];
        }
        if line.last() == Some(&b'\r') {
            line = &line[..line.len() - 1];
        }
        Ok(Some(String::from_utf8_lossy(line).into_owned()))
    }
}

/// Parses `n` whitespace-separated numbers.
pub(crate) fn parse_numbers<T: std::str::FromStr>(
    path: &Path,
    key: &str,
    value: &str,
    n: usize,
) -> Result<Vec<T>, InputError> {
    let parts: Vec<&str> = value.split_whitespace().collect();
    if parts.len() != n {
        return Err(format_err(
            path,
            format!(
                "`{key}` has {} values (`{}`), expected {n}",
                parts.len(),
                excerpt(value)
            ),
        ));
    }
    parts
        .iter()
        .map(|p| {
            p.parse::<T>().map_err(|_| {
                format_err(
                    path,
                    format!("`{key}`: `{}` is not a valid number", excerpt(p)),
                )
            })
        })
        .collect()
}
