//! Input volumes for conversion: headerless raw, NRRD, NIfTI-1 and MetaImage.
//!
//! Every format becomes a [`VolumeSource`] that streams z-slices in order, so conversion holds
//! only a slab in memory. [`open`] picks the format from the file name.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::converted::{Converted, SampleMeta, SampleSource};
use crate::error::{excerpt, InputError};
use crate::sample::{Rounding, Scaling};
use crate::source::VolumeSource;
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

/// What inputs with a header may need beyond their header.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HeaderOptions {
    /// The time point of a 4-D volume (default 0; refused beyond the last).
    pub time: Option<u64>,
    /// Whether values may be rounded to f32 where the conversion rule would refuse
    /// (`--dtype f32`; [`crate::sample`]).
    pub rounding: Rounding,
}

impl HeaderOptions {
    /// The options a raw-style `--dtype` implies for a file with a header: `f32` accepts
    /// rounding to f32; other types are ignored (the header gives the type).
    pub fn from_raw(raw: &RawOptions) -> HeaderOptions {
        HeaderOptions {
            time: None,
            rounding: if raw.voxel_type == Some(VoxelType::F32) {
                Rounding::Accept
            } else {
                Rounding::Refuse
            },
        }
    }
}

/// A header format's voxels: the file's samples converted by [`crate::sample`]'s rule.
pub type HeaderSource = Converted<Box<dyn SampleSource + Send>>;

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
    /// `.mhd`/`.mha`; a `.hdr` or `.img` (either gzipped) is NIfTI when it (or, for `.img`, the
    /// `.hdr` beside it) starts with a NIfTI or Analyze header; anything else is raw.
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
        } else if ((name.ends_with(".hdr") || name.ends_with(".hdr.gz"))
            && nifti::has_nifti_header(path))
            || ((name.ends_with(".img") || name.ends_with(".img.gz"))
                && nifti::pair_header(path).is_some_and(|h| nifti::has_nifti_header(&h)))
        {
            InputFormat::Nifti
        } else {
            InputFormat::Raw
        }
    }
}

/// Opens an input volume of any supported format as a slice stream (`--dtype f32` in `raw`
/// accepts rounding for formats with a header, as [`HeaderOptions::from_raw`] says).
pub fn open(path: &Path, raw: &RawOptions) -> Result<Box<dyn VolumeSource + Send>, InputError> {
    let format = InputFormat::from_path(path);
    if format == InputFormat::Raw {
        return Ok(Box::new(open_raw(path, raw)?));
    }
    open_with(path, format, &HeaderOptions::from_raw(raw))
}

/// Opens a file with a header as `format`.
pub fn open_with(
    path: &Path,
    format: InputFormat,
    opts: &HeaderOptions,
) -> Result<Box<dyn VolumeSource + Send>, InputError> {
    match format {
        InputFormat::Raw => Err(format_err(path, "headerless raw input needs RawOptions")),
        InputFormat::Nrrd => Ok(Box::new(open_nrrd(path, opts)?)),
        InputFormat::Nifti => Ok(Box::new(open_nifti(path, opts)?)),
        InputFormat::MetaImage => Ok(Box::new(open_metaimage(path, opts)?)),
    }
}

/// Opens a headerless raw file; `--dims` and `--dtype` are required and the file size must
/// match them exactly.
pub fn open_raw(path: &Path, raw: &RawOptions) -> Result<HeaderSource, InputError> {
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
    let meta = SampleMeta {
        dims,
        sample: ty.into(),
        spacing: raw.spacing.unwrap_or([1.0; 3]),
        origin: [0.0; 3],
    };
    let open = || -> Result<Box<dyn SampleSource + Send>, InputError> {
        Ok(Box::new(StreamSource::open(
            path,
            0,
            Encoding::Plain,
            0,
            meta.clone(),
            raw.byte_order,
        )?))
    };
    Converted::open(path, open, Scaling::IDENTITY, Rounding::Refuse)
}

// ---- shared by the header formats ----

/// How the voxel bytes of a data file are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Compression {
    None,
    Gzip,
    Zlib,
    Bzip2,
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

/// Where a header format's voxels are, and what they are.
#[derive(Clone, Debug)]
pub(crate) struct DataLayout<'a> {
    /// The header (geometry errors name it).
    pub header: &'a Path,
    /// The file with the voxels (data errors name it).
    pub data: &'a Path,
    pub offset: u64,
    pub skip: Skip,
    pub compression: Compression,
    pub meta: SampleMeta,
    pub order: ByteOrder,
    /// Volumes in the file (a 4-D time series; 1 for 3-D).
    pub volumes: u64,
}

impl DataLayout<'_> {
    /// Opens volume `opts.time` of the layout, converted by the rule of [`crate::sample`]
    /// with `scaling`.
    pub(crate) fn open(
        &self,
        scaling: Scaling,
        opts: &HeaderOptions,
    ) -> Result<HeaderSource, InputError> {
        let t = opts.time.unwrap_or(0);
        if t >= self.volumes {
            return Err(format_err(
                self.header,
                format!(
                    "--time {t}: the file holds {} time point{} (0..{})",
                    self.volumes,
                    if self.volumes == 1 { "" } else { "s" },
                    self.volumes - 1
                ),
            ));
        }
        let open = || -> Result<Box<dyn SampleSource + Send>, InputError> {
            Ok(Box::new(self.open_volume(t)?))
        };
        Converted::open(self.header, open, scaling, opts.rounding)
    }

    fn open_volume(&self, t: u64) -> Result<StreamSource, InputError> {
        let one = stream::check_dims(self.header, self.meta.dims, self.meta.sample)?;
        let total = one
            .checked_mul(self.volumes)
            .ok_or_else(|| format_err(self.header, "data size overflows"))?;
        let (before, after) = (one * t, total - one * (t + 1));
        open_data(self, before, after)
    }
}

/// The voxel stream of volume `before / volume bytes` of a layout.
fn open_data(l: &DataLayout<'_>, before: u64, after: u64) -> Result<StreamSource, InputError> {
    let (header, data, offset, skip, compression, meta, order) = (
        l.header,
        l.data,
        l.offset,
        l.skip,
        l.compression,
        l.meta.clone(),
        l.order,
    );
    let expected = stream::check_dims(header, meta.dims, meta.sample)? + before + after;
    stream::check_spacing(header, meta.spacing)?;
    let encoding = match compression {
        Compression::None => Encoding::Plain,
        Compression::Gzip => Encoding::Gzip,
        Compression::Zlib => Encoding::Zlib,
        Compression::Bzip2 => Encoding::Bzip2,
    };
    match (encoding, skip) {
        (Encoding::Plain, Skip::Bytes(n)) => {
            let start = offset
                .checked_add(n)
                .ok_or_else(|| format_err(data, "data offset overflows"))?;
            StreamSource::open_part(data, start, encoding, before, after, meta, order)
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
            StreamSource::open_part(data, len - expected, encoding, before, after, meta, order)
        }
        (_, Skip::AtEnd) => Err(format_err(
            data,
            "a skip of -1 (data at the end of the file) is only valid for uncompressed data",
        )),
        (_, Skip::Bytes(n)) => {
            let skip = n
                .checked_add(before)
                .ok_or_else(|| format_err(data, "data offset overflows"))?;
            StreamSource::open_part(data, offset, encoding, skip, after, meta, order)
        }
    }
}

/// A direction is along a coordinate axis when its other components are at most this fraction
/// of its largest one (writers leave rounding noise such as 1e-17).
pub const AXIS_TOLERANCE: f64 = 1e-6;

/// The note for a header whose axis directions (`dirs[a]`: the world direction of data axis
/// `a`) are not each along a different coordinate axis — a rotation or shear, which brickcast
/// does not apply (every input is converted in its voxel index frame, with per-axis spacing);
/// `None` for flips and permutations, which need no note. `what` names the header field.
pub fn rotation_note(what: &str, dirs: &[[f64; 3]; 3]) -> Option<String> {
    let mut seen = [false; 3];
    let mut aligned = true;
    for d in dirs {
        let largest = d.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        if !(largest.is_finite() && largest > 0.0) {
            continue;
        }
        let along: Vec<usize> = (0..3)
            .filter(|&i| d[i].abs() > AXIS_TOLERANCE * largest)
            .collect();
        if along.len() != 1 || seen[along[0]] {
            aligned = false;
            break;
        }
        seen[along[0]] = true;
    }
    if aligned {
        return None;
    }
    let v: Vec<String> = dirs
        .iter()
        .map(|d| {
            let n = d
                .iter()
                .map(|c| c * c)
                .sum::<f64>()
                .sqrt()
                .max(f64::MIN_POSITIVE);
            format!("({:.4},{:.4},{:.4})", d[0] / n, d[1] / n, d[2] / n)
        })
        .collect();
    Some(format!(
        "{what} is rotated or sheared (axis directions {}); converted in the voxel index frame \
         without that rotation, as every brickcast input is",
        v.join(" ")
    ))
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
