//! NIfTI and Analyze input: NIfTI-1 and NIfTI-2, single-file (`.nii`, `.nii.gz`) or as a
//! header/image pair (`.hdr` + `.img`, either gzipped), and Analyze 7.5 pairs. The format is
//! recognised by the header (`sizeof_hdr` 348 or 540 in either byte order, then the magic),
//! not by the file name; the voxels after `vox_offset` are streamed slice by slice.
//!
//! The header is parsed here, field by field at the offsets of the NIfTI-1 and NIfTI-2
//! standards (the `nifti` crate reads neither NIfTI-2 nor Analyze).
//!
//! * Datatypes: uint8, int8, uint16, int16, uint32, int32, uint64, int64, float32 and
//!   float64, converted by the one rule of [`crate::sample`] (i8 → i16; wider integers to
//!   the first of i16/u16 that holds the values; f64 to f32 only when exact, unless
//!   `--dtype f32`). Colour and complex datatypes are refused by name; `bitpix` must match.
//! * Scaling: `scl_slope`/`scl_inter` are applied by the same rule (integer factors on
//!   integers stay integer, others become f32). As in nibabel, a slope of 0 or NaN means no
//!   scaling; an infinite slope, or a valid slope with a non-finite intercept, is refused.
//!   Analyze files take SPM's scale factor (`funused1`, intercept `funused2`), else the
//!   `glmin..glmax` → `cal_min..cal_max` map, as nibabel's SPM2 Analyze reader does.
//! * Dimensions: `dim[0]` 1 to 7; `dim[4]` is time, of which `--time T` picks one volume
//!   (default 0); a fifth dimension of more than one (vector or colour components) is refused
//!   until stores hold channels, and so are sixth and seventh ones.
//! * Geometry: spacing is `|pixdim[1..4]|`; the origin (informational) is the qform offset,
//!   else the sform translation. A rotated sform (or qform, when no sform is set) is not
//!   applied: the volume is converted in its index frame and a note names the rotation.

use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use super::stream::open_file;
use super::{
    format_err, io_err, rotation_note, unsupported, ByteOrder, Compression, DataLayout,
    HeaderOptions, HeaderSource, Skip,
};
use crate::converted::SampleMeta;
use crate::error::{InputError, Num};
use crate::sample::{SampleType, Scaling};

const NIFTI1_HEADER: usize = 348;
const NIFTI2_HEADER: usize = 540;

/// An f32 header value as the f64 of its shortest decimal form (`0.8f32` → `0.8`, not
/// `0.800000011920929`): what the writer of the file meant.
fn widen(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

/// Reads up to `buf.len()` bytes; returns how many were read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Which header layout a file has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Nifti1,
    Nifti2,
    Analyze,
}

/// The header fields brickcast uses, in f64/i64 whatever the layout.
struct Header {
    kind: Kind,
    big: bool,
    /// Voxels in a separate `.img` file.
    pair: bool,
    dim: [i64; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f64; 8],
    vox_offset: f64,
    scaling: Option<(f64, f64)>,
    qform_code: i32,
    sform_code: i32,
    quatern: [f64; 6],
    srow: [[f64; 4]; 3],
}

/// Field reader over a header's bytes in its byte order.
struct Fields<'a> {
    b: &'a [u8],
    big: bool,
}

impl Fields<'_> {
    fn bytes<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut a: [u8; N] = self.b[at..at + N].try_into().expect("in header");
        if self.big {
            a.reverse();
        }
        a
    }
    fn i16(&self, at: usize) -> i16 {
        i16::from_le_bytes(self.bytes(at))
    }
    fn i32(&self, at: usize) -> i32 {
        i32::from_le_bytes(self.bytes(at))
    }
    fn i64(&self, at: usize) -> i64 {
        i64::from_le_bytes(self.bytes(at))
    }
    fn f32(&self, at: usize) -> f64 {
        widen(f32::from_le_bytes(self.bytes(at)))
    }
    /// An f32 field's exact value: scale factors are applied as the file holds them (as
    /// nibabel does), not as their shortest decimal form.
    fn f32_exact(&self, at: usize) -> f64 {
        f32::from_le_bytes(self.bytes(at)) as f64
    }
    fn f64(&self, at: usize) -> f64 {
        f64::from_le_bytes(self.bytes(at))
    }
}

/// Opens a file for reading, gunzipping it when it starts with the gzip magic.
fn open_maybe_gzip(path: &Path) -> Result<(Box<dyn Read>, bool), InputError> {
    let io = io_err(path);
    let mut file = BufReader::new(open_file(path)?.0);
    let mut magic = [0u8; 2];
    let got = read_full(&mut file, &mut magic).map_err(&io)?;
    let gzip = got == 2 && magic == [0x1f, 0x8b];
    let file = BufReader::new(open_file(path)?.0);
    Ok(if gzip {
        (Box::new(flate2::read::MultiGzDecoder::new(file)), true)
    } else {
        (Box::new(file), false)
    })
}

/// The `sizeof_hdr` a file starts with, if it is 348 or 540 in either byte order:
/// (header size, big endian).
fn sniff(first4: [u8; 4]) -> Option<(usize, bool)> {
    for (v, big) in [
        (i32::from_le_bytes(first4), false),
        (i32::from_be_bytes(first4), true),
    ] {
        if v == NIFTI1_HEADER as i32 || v == NIFTI2_HEADER as i32 {
            return Some((v as usize, big));
        }
    }
    None
}

/// Whether `path` starts with a NIfTI-1, NIfTI-2 or Analyze header (gzipped or not): how a
/// `.hdr`/`.img` pair is told from headerless raw data.
pub(crate) fn has_nifti_header(path: &Path) -> bool {
    let Ok((mut r, _)) = open_maybe_gzip(path) else {
        return false;
    };
    let mut b = [0u8; 4];
    matches!(read_full(&mut r, &mut b), Ok(4)) && sniff(b).is_some()
}

fn parse_header(path: &Path) -> Result<Header, InputError> {
    let bad = |what: String| format_err(path, what);
    let (mut reader, _) = open_maybe_gzip(path)?;
    // Read sizeof_hdr first, then no more than that header: a gzip stream holding a smaller
    // file must not be read past its end here (trailing bytes are reported by the stream).
    let mut hb = vec![0u8; NIFTI2_HEADER];
    let mut got = read_full(&mut reader, &mut hb[..4]).map_err(io_err(path))?;
    if got == 4 {
        if let Some((size, _)) = sniff(hb[..4].try_into().expect("4")) {
            got += read_full(&mut reader, &mut hb[4..size]).map_err(io_err(path))?;
        }
    }
    if got < 4 {
        return Err(bad(format!(
            "{got} bytes is too short for a NIfTI header ({NIFTI1_HEADER} bytes)"
        )));
    }
    let (size, big) = sniff(hb[..4].try_into().expect("4")).ok_or_else(|| {
        bad(format!(
            "not a NIfTI or Analyze file (sizeof_hdr is {}, expected {NIFTI1_HEADER} or \
             {NIFTI2_HEADER})",
            i32::from_le_bytes(hb[..4].try_into().expect("4"))
        ))
    })?;
    if got < size {
        return Err(bad(format!(
            "{got} bytes is too short for a {} header ({size} bytes)",
            if size == NIFTI2_HEADER {
                "NIfTI-2"
            } else {
                "NIfTI-1"
            }
        )));
    }
    let f = Fields { b: &hb, big };
    if size == NIFTI2_HEADER {
        let magic = &hb[4..8];
        let pair = match magic {
            b"n+2\0" => false,
            b"ni2\0" => true,
            _ => {
                return Err(bad(format!(
                    "not a NIfTI-2 file (magic {:?}, expected \"n+2\" or \"ni2\")",
                    String::from_utf8_lossy(magic)
                )))
            }
        };
        let slope = f.f64(176);
        return Ok(Header {
            kind: Kind::Nifti2,
            big,
            pair,
            dim: std::array::from_fn(|i| f.i64(16 + 8 * i)),
            datatype: f.i16(12),
            bitpix: f.i16(14),
            pixdim: std::array::from_fn(|i| f.f64(104 + 8 * i)),
            vox_offset: f.i64(168) as f64,
            scaling: nifti_scaling(path, slope, f.f64(184))?,
            qform_code: f.i32(344),
            sform_code: f.i32(348),
            quatern: std::array::from_fn(|i| f.f64(352 + 8 * i)),
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f.f64(400 + 32 * r + 8 * c))),
        });
    }
    let magic = &hb[344..348];
    let single = {
        let n = path.to_string_lossy().to_ascii_lowercase();
        n.ends_with(".nii") || n.ends_with(".nii.gz")
    };
    let (kind, pair) =
        match magic {
            b"n+1\0" => (Kind::Nifti1, false),
            b"ni1\0" if single => return Err(bad(
                "magic \"ni1\" (a header/image pair) in a single-file .nii: a pair's header is \
                 named .hdr, its voxels .img"
                    .into(),
            )),
            b"ni1\0" => (Kind::Nifti1, true),
            _ if single => {
                return Err(bad(format!(
                    "not a NIfTI-1 file (magic {:?}, expected \"n+1\")",
                    String::from_utf8_lossy(&magic[..3])
                )))
            }
            _ => (Kind::Analyze, true),
        };
    let dim = std::array::from_fn(|i| f.i16(40 + 2 * i) as i64);
    let scaling = match kind {
        Kind::Analyze => analyze_scaling(&f),
        _ => nifti_scaling(path, f.f32_exact(112), f.f32_exact(116))?,
    };
    let (qform_code, sform_code) = match kind {
        Kind::Analyze => (0, 0),
        _ => (f.i16(252) as i32, f.i16(254) as i32),
    };
    Ok(Header {
        kind,
        big,
        pair,
        dim,
        datatype: f.i16(70),
        bitpix: f.i16(72),
        pixdim: std::array::from_fn(|i| f.f32(76 + 4 * i)),
        vox_offset: f.f32(108),
        scaling,
        qform_code,
        sform_code,
        quatern: std::array::from_fn(|i| f.f32(256 + 4 * i)),
        srow: std::array::from_fn(|r| std::array::from_fn(|c| f.f32(280 + 16 * r + 4 * c))),
    })
}

/// NIfTI's scale factors: slope 0 or NaN is no scaling (as nibabel reads it).
fn nifti_scaling(path: &Path, slope: f64, inter: f64) -> Result<Option<(f64, f64)>, InputError> {
    if slope == 0.0 || slope.is_nan() {
        return Ok(None);
    }
    if !slope.is_finite() || !inter.is_finite() {
        return Err(format_err(
            path,
            format!(
                "scl_slope = {}, scl_inter = {}: the scale factors must be finite",
                Num(slope),
                Num(inter)
            ),
        ));
    }
    Ok(Some((slope, inter)))
}

/// SPM's Analyze scale factors, as nibabel's `Spm2AnalyzeHeader` reads them.
fn analyze_scaling(f: &Fields<'_>) -> Option<(f64, f64)> {
    let slope = f.f32_exact(112);
    if slope.is_finite() && slope != 0.0 {
        let inter = f.f32_exact(116);
        return Some((slope, if inter.is_finite() { inter } else { 0.0 }));
    }
    let (glmax, glmin) = (f.i32(140) as f64, f.i32(144) as f64);
    let (cal_max, cal_min) = (f.f32_exact(124), f.f32_exact(128));
    let (unscaled, scaled) = (glmax - glmin, cal_max - cal_min);
    if unscaled != 0.0 && scaled != 0.0 && scaled.is_finite() {
        let slope = scaled / unscaled;
        return Some((slope, cal_min - slope * glmin));
    }
    None
}

fn sample_type(path: &Path, h: &Header) -> Result<SampleType, InputError> {
    let t = match h.datatype {
        2 => SampleType::U8,
        4 => SampleType::I16,
        8 => SampleType::I32,
        16 => SampleType::F32,
        64 => SampleType::F64,
        256 => SampleType::I8,
        512 => SampleType::U16,
        768 => SampleType::U32,
        1024 => SampleType::I64,
        1280 => SampleType::U64,
        c @ (128 | 2304) => {
            return Err(unsupported(
                path,
                format!(
                    "colour voxels (datatype {c}, {}); brickcast stores one grey channel",
                    if c == 128 { "RGB24" } else { "RGBA32" }
                ),
            ))
        }
        c @ (32 | 1792 | 2048) => {
            return Err(unsupported(
                path,
                format!("complex voxels (datatype {c}); brickcast stores real values"),
            ))
        }
        c @ (1 | 1536) => {
            return Err(unsupported(
                path,
                format!(
                    "datatype {c} ({}); supported: integers of 8 to 64 bits, float32, float64",
                    if c == 1 { "binary" } else { "float128" }
                ),
            ))
        }
        c => return Err(format_err(path, format!("unknown datatype code {c}"))),
    };
    let bits = 8 * t.size() as i16;
    if h.bitpix != bits {
        return Err(format_err(
            path,
            format!(
                "bitpix {} does not match datatype {} ({t}, {bits} bits per voxel)",
                h.bitpix, h.datatype
            ),
        ));
    }
    Ok(t)
}

/// The image file of a pair: the header's name with `.img` for `.hdr` (`.img.gz` for
/// `.hdr.gz`), or the file itself when it was given as the `.img`.
fn image_file(header: &Path) -> Result<PathBuf, InputError> {
    let name = header.file_name().map(|n| n.to_string_lossy().into_owned());
    let name = name.unwrap_or_default();
    let lower = name.to_ascii_lowercase();
    let candidates: Vec<String> = if let Some(stem) = lower.strip_suffix(".hdr.gz") {
        let stem = &name[..stem.len()];
        vec![format!("{stem}.img.gz"), format!("{stem}.img")]
    } else if let Some(stem) = lower.strip_suffix(".hdr") {
        let stem = &name[..stem.len()];
        vec![format!("{stem}.img"), format!("{stem}.img.gz")]
    } else {
        return Err(format_err(
            header,
            "a NIfTI/Analyze header with separate voxels must be named .hdr (its voxels in the \
             .img beside it)",
        ));
    };
    let dir = header.parent().unwrap_or(Path::new(""));
    for c in &candidates {
        let p = dir.join(c);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(format_err(
        header,
        format!(
            "image file `{}` of this header/image pair not found",
            dir.join(&candidates[0]).display()
        ),
    ))
}

/// The header of a pair given by its image file (`x.img` → `x.hdr`), if it exists.
pub(crate) fn pair_header(img: &Path) -> Option<PathBuf> {
    let name = img.file_name()?.to_string_lossy().into_owned();
    let lower = name.to_ascii_lowercase();
    let stem_len = lower
        .strip_suffix(".img.gz")
        .or_else(|| lower.strip_suffix(".img"))?
        .len();
    let stem = &name[..stem_len];
    let dir = img.parent().unwrap_or(Path::new(""));
    [format!("{stem}.hdr"), format!("{stem}.hdr.gz")]
        .into_iter()
        .map(|n| dir.join(n))
        .find(|p| p.is_file())
}

/// Opens a NIfTI-1, NIfTI-2 or Analyze volume (a `.nii`/`.nii.gz`, or the `.hdr` or `.img`
/// of a pair) as a slice stream.
pub fn open_nifti(path: &Path, opts: &HeaderOptions) -> Result<HeaderSource, InputError> {
    let lower = path.to_string_lossy().to_ascii_lowercase();
    if lower.ends_with(".img") || lower.ends_with(".img.gz") {
        if let Some(h) = pair_header(path) {
            return open_nifti(&h, opts);
        }
    }
    let bad = |what: String| format_err(path, what);
    let h = parse_header(path)?;
    let nd = h.dim[0];
    if !(1..=7).contains(&nd) {
        return Err(bad(format!(
            "dim[0] = {nd}: the number of dimensions must be 1 to 7"
        )));
    }
    let nd = nd as usize;
    let size = |a: usize| if a <= nd { h.dim[a] } else { 1 };
    for a in 1..=nd {
        if h.dim[a] <= 0 {
            return Err(bad(format!(
                "dim[{a}] = {}: every dimension must be at least 1",
                h.dim[a]
            )));
        }
    }
    if let Some(a) = (5..=nd).find(|&a| h.dim[a] != 1) {
        return Err(unsupported(
            path,
            format!(
                "{nd}-D NIfTI with dim[{a}] = {}: {}",
                h.dim[a],
                if a == 5 {
                    "vector or colour components become channels once stores hold channels; \
                     only one value per voxel (and time, dim[4]) is read today"
                } else {
                    "only space (dim[1..3]) and time (dim[4]) are read"
                }
            ),
        ));
    }
    let dims = [size(1) as u64, size(2) as u64, size(3) as u64];
    let volumes = size(4) as u64;
    let sample = sample_type(path, &h)?;

    let mut spacing = [1.0f64; 3];
    for (a, out) in spacing.iter_mut().enumerate() {
        let p = h.pixdim[a + 1].abs();
        if a < nd && (!p.is_finite() || p == 0.0) {
            return Err(bad(format!(
                "pixdim[{}] = {}: voxel spacing must be finite and non-zero",
                a + 1,
                Num(h.pixdim[a + 1])
            )));
        }
        if a < nd {
            *out = p;
        }
    }
    let origin = if h.qform_code <= 0 && h.sform_code > 0 {
        [h.srow[0][3], h.srow[1][3], h.srow[2][3]]
    } else {
        [h.quatern[3], h.quatern[4], h.quatern[5]]
    };
    let mut notes = Vec::new();
    if let Some(n) = orientation_note(&h) {
        notes.push(n);
    }

    let vox = h.vox_offset;
    let min_offset = if h.pair {
        0.0
    } else if h.kind == Kind::Nifti2 {
        NIFTI2_HEADER as f64
    } else {
        NIFTI1_HEADER as f64
    };
    if !vox.is_finite() || vox < min_offset || vox.fract() != 0.0 || vox > u64::MAX as f64 / 2.0 {
        return Err(bad(format!(
            "vox_offset {}: must be a whole number of bytes, at least {min_offset}",
            Num(vox)
        )));
    }
    let data = if h.pair {
        image_file(path)?
    } else {
        path.to_path_buf()
    };
    let (_, gzip) = open_maybe_gzip(&data)?;
    let order = if h.big {
        ByteOrder::Big
    } else {
        ByteOrder::Little
    };
    let meta = SampleMeta {
        dims,
        sample,
        spacing,
        origin,
    };
    let layout = DataLayout {
        header: path,
        data: &data,
        offset: if gzip { 0 } else { vox as u64 },
        skip: Skip::Bytes(if gzip { vox as u64 } else { 0 }),
        compression: if gzip {
            Compression::Gzip
        } else {
            Compression::None
        },
        meta,
        order,
        volumes,
    };
    let scaling = match h.scaling {
        Some((slope, intercept)) => Scaling { slope, intercept },
        None => Scaling::IDENTITY,
    };
    Ok(layout.open(scaling, opts)?.with_notes(notes))
}

/// The note for a rotated orientation: the sform when set, else the qform.
fn orientation_note(h: &Header) -> Option<String> {
    if h.sform_code > 0 {
        let d = std::array::from_fn(|c| [h.srow[0][c], h.srow[1][c], h.srow[2][c]]);
        return rotation_note("the sform", &d);
    }
    if h.qform_code > 0 {
        let [b, c, d] = [h.quatern[0], h.quatern[1], h.quatern[2]];
        let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
        let r = [
            [
                a * a + b * b - c * c - d * d,
                2.0 * (b * c - a * d),
                2.0 * (b * d + a * c),
            ],
            [
                2.0 * (b * c + a * d),
                a * a + c * c - b * b - d * d,
                2.0 * (c * d - a * b),
            ],
            [
                2.0 * (b * d - a * c),
                2.0 * (c * d + a * b),
                a * a + d * d - c * c - b * b,
            ],
        ];
        let dirs = std::array::from_fn(|col| [r[0][col], r[1][col], r[2][col]]);
        return rotation_note("the qform", &dirs);
    }
    None
}
