//! TIFF input through the `tiff` crate: one multi-page TIFF, BigTIFF or OME-TIFF file
//! ([`open_tiff`]), or a stack of single-slice TIFF files, a directory of them or a glob
//! pattern, in natural sort order ([`open_tiff_stack`]).
//!
//! **Read.** Every page (or file) is one z-slice of one grey channel, of 8, 16, 32 or 64 bits:
//! unsigned or signed integers (u8, i8, u16, i16, u32, i32, u64, i64) or IEEE floats (f16,
//! f32, f64); uncompressed, PackBits, LZW, deflate (8 and 32946) or zstd (50000), with or
//! without a predictor, in strips or tiles. The samples become stored voxels by the one rule
//! of [`brickcast_store::sample`] (through [`Converted`]): u8, u16, i16 and f32 as they are;
//! i8 as i16; u32, i32, u64 and i64 as the first of i16, u16 that holds every value of the
//! file (a first pass over the pages finds the range), else f32 when every value is an
//! integer within ±2^24, else refused unless `--dtype f32` accepts the rounding; f16 widened
//! to f32 (exact); f64 as f32 when every value survives the rounding (a first pass checks),
//! else refused unless `--dtype f32` accepts it. Any other `--dtype` is ignored: the file
//! gives the type.
//!
//! **Refused**, with one line naming the file (and the page, counted from 1 along the
//! directory chain): other bit depths (1-bit, 12-bit, 24-bit), several samples per pixel
//! (RGB, grey with alpha, palettes) or planes, pages of different sizes or types, and the
//! compressions the `tiff` crate has no decoder for — LZMA (34925), JPEG (6, 7), JPEG 2000,
//! JPEG XL, WebP, LERC, CCITT fax — each named, with the advice to re-save the file with one
//! that is read. Pages marked as reduced-resolution copies or masks (NewSubfileType bits 0
//! and 2: thumbnails, pyramid levels) are skipped.
//!
//! **Hostile files.** Before the decoder sees a file, its directory chain is checked against
//! the file's length (`ifd.rs`): a tag whose value count would reach past the end of the
//! file, or a directory that does, is refused, so no buffer is ever sized from a corrupted
//! count; the decoder's own limits bound a tag's values to [`MAX_TAG_BYTES`] (64 MiB) as a
//! second line, and tiles more than 65536 samples wider or longer than the page are refused.
//! A panic inside the decoder is caught and becomes an error naming the file. A stack entry
//! that is not a readable regular file (dangling link, FIFO, directory, no permission) is an
//! error naming it: no slice is ever left out silently.
//!
//! The pages are checked first, from their directories only; the voxels are then decoded one
//! page at a time, so memory stays at one slice (two passes when the rule needs the values'
//! range).
//!
//! Spacing comes from the first page's ImageDescription where it gives one — OME-XML
//! (`PhysicalSizeX/Y/Z`), or an ImageJ description (`spacing=` for z, x and y from
//! XResolution/YResolution) — else from `--spacing`, else 1. An OME-TIFF or ImageJ hyperstack
//! with several channels or time points reads the planes of `--channel` and `--time` (default
//! 0), in the OME `DimensionOrder` or ImageJ's channel-slice-frame order.

mod ifd;
mod ome;
mod stack;

use std::fs::File;
use std::io::{self, BufReader, Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use ::tiff::decoder::{Decoder, DecodingSampleType, Limits};
use ::tiff::tags::Tag;
use ::tiff::{ColorType, TiffError};
use brickcast_store::input::HeaderOptions;
use brickcast_store::sample::{Rounding, SampleType, Scaling};
use brickcast_store::{
    Converted, GeometryError, InputError, SampleMeta, SampleSource, VolumeMeta, VolumeSource,
    MAX_DIM,
};

pub use stack::{natural_cmp, open_tiff_stack, TiffStackSource};

use crate::InputOptions;

type TiffDecoder = Decoder<BufReader<File>>;

/// How a page's samples are decoded: as one of the input sample types, or as IEEE half
/// floats, which are widened to f32 here (every f16 value is exact in f32).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Decoded {
    Plain(SampleType),
    F16,
}

impl Decoded {
    fn name(self) -> &'static str {
        match self {
            Decoded::Plain(t) => t.name(),
            Decoded::F16 => "f16",
        }
    }

    /// The sample type the page yields to the conversion rule.
    fn sample(self) -> SampleType {
        match self {
            Decoded::Plain(t) => t,
            Decoded::F16 => SampleType::F32,
        }
    }

    /// Bytes per decoded sample.
    fn bytes(self) -> usize {
        match self {
            Decoded::Plain(t) => t.size(),
            Decoded::F16 => 2,
        }
    }
}

/// Size and sample type of one page, as its directory gives them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Layout {
    width: u32,
    height: u32,
    sample: Decoded,
}

impl std::fmt::Display for Layout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{} {}", self.width, self.height, self.sample.name())
    }
}

impl Layout {
    fn decoded_bytes(&self) -> usize {
        self.width as usize * self.height as usize * self.sample.bytes()
    }
}

/// Most bytes of one tag's values (64 MiB: OME-XML grows with the plane count).
pub const MAX_TAG_BYTES: usize = 64 << 20;

/// Most samples a tile may be wide or long beyond the page itself (a tile row is one buffer
/// of the decoder's).
const MAX_TILE_SIDE: u64 = 1 << 16;

/// Decoder limits. In the `tiff` crate, `decoding_buffer_size` bounds what it allocates from
/// a tag's value count (the values themselves, or 32-byte `Value`s per count): 64 MiB. The
/// slice buffers are ours, sized after the dims are checked; nothing is allocated from a
/// strip's or tile's byte count, whose limit is therefore lifted (a one-strip page of more
/// than the default 128 MiB is valid).
fn limits() -> Limits {
    let mut l = Limits::default();
    l.decoding_buffer_size = MAX_TAG_BYTES;
    l.intermediate_buffer_size = usize::MAX;
    l
}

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

/// "page N: " for a multi-page file (pages counted from 1), nothing for a stack's file.
fn page_prefix(page: Option<usize>) -> String {
    page.map(|p| format!("page {}: ", p + 1))
        .unwrap_or_default()
}

/// Turns a `tiff` crate error into a one-line input error naming `path` (and the page).
fn tiff_err(path: &Path, page: Option<usize>, e: TiffError) -> InputError {
    let pre = page_prefix(page);
    // One line, and not a page of it: a corrupted tag can make the decoder list hundreds of
    // values in its message.
    let line = |e: &dyn std::fmt::Display| {
        let l = e
            .to_string()
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ");
        if l.chars().count() > 200 {
            format!("{}…", l.chars().take(200).collect::<String>())
        } else {
            l
        }
    };
    match e {
        TiffError::IoError(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
            format_err(path, format!("{pre}truncated TIFF: {}", line(&e)))
        }
        TiffError::IoError(e) => format_err(path, format!("{pre}read error: {}", line(&e))),
        TiffError::FormatError(e) => {
            format_err(path, format!("{pre}not a valid TIFF: {}", line(&e)))
        }
        TiffError::UnsupportedError(e) => unsupported(path, format!("{pre}TIFF: {}", line(&e))),
        TiffError::LimitsExceeded => format_err(
            path,
            format!(
                "{pre}a TIFF tag value is larger than the reader allows ({} MiB)",
                MAX_TAG_BYTES >> 20
            ),
        ),
        e => format_err(path, format!("{pre}TIFF: {}", line(&e))),
    }
}

/// Runs `f`, which calls into the `tiff` crate, turning a panic inside it into an error
/// naming the file (and page): the decoder is not trusted never to panic on a hostile file.
fn guarded<T>(
    path: &Path,
    page: Option<usize>,
    f: impl FnOnce() -> Result<T, InputError>,
) -> Result<T, InputError> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        let msg: String = msg.split_whitespace().collect::<Vec<_>>().join(" ");
        let msg: String = msg.chars().take(120).collect();
        Err(format_err(
            path,
            format!(
                "{}the TIFF decoder failed on this file (it panicked: {msg})",
                page_prefix(page)
            ),
        ))
    })
}

/// Why `path` is not a regular file, if it is not one (following symbolic links), or the
/// error that stat gives. A FIFO would block `open`, a directory is no TIFF; a dangling
/// link is named as such.
fn check_regular(path: &Path) -> Result<u64, InputError> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Ok(m.len()),
        Ok(m) => {
            use std::os::unix::fs::FileTypeExt;
            let t = m.file_type();
            let what = if t.is_dir() {
                "a directory"
            } else if t.is_fifo() {
                "a FIFO (named pipe)"
            } else if t.is_socket() {
                "a socket"
            } else if t.is_block_device() || t.is_char_device() {
                "a device"
            } else {
                "not a regular file"
            };
            Err(format_err(path, format!("is {what}, not a TIFF file")))
        }
        Err(e)
            if e.kind() == io::ErrorKind::NotFound
                && std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) =>
        {
            Err(format_err(
                path,
                "is a dangling symbolic link (its target does not exist)",
            ))
        }
        Err(source) => Err(InputError::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

/// Opens `path` (a regular file), checks its directory chain against its length, and reads
/// its first directory.
fn open_decoder(path: &Path) -> Result<TiffDecoder, InputError> {
    check_regular(path)?;
    let mut file = File::open(path).map_err(|source| InputError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let len = file.metadata().map_err(io)?.len();
    ifd::check_directories(path, &file, len)?;
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    guarded(path, None, || {
        Decoder::new(BufReader::new(file))
            .map(|d| d.with_limits(limits()))
            .map_err(|e| tiff_err(path, None, e))
    })
}

/// The name of a TIFF compression scheme the decoder does not read, if `c` is one.
fn unread_compression(c: u16) -> Option<&'static str> {
    Some(match c {
        1 | 5 | 8 | 32946 | 32773 | 50000 => return None,
        2 => "CCITT modified Huffman",
        3 => "CCITT Group 3 fax",
        4 => "CCITT Group 4 fax",
        6 => "old-style JPEG",
        7 => "JPEG",
        34712 => "JPEG 2000",
        34887 => "LERC",
        34925 => "LZMA",
        50001 => "WebP",
        50002 | 52546 => "JPEG XL",
        _ => "an unknown scheme",
    })
}

/// The most bytes one stored byte may decode to under TIFF compression `c` (deflate's
/// 1032:1, zstd's 128 KiB run per 4-byte block, …), rounded up.
fn max_expansion(c: u16) -> u64 {
    match c {
        1 => 1,
        32773 => 64,
        5 => 4096,
        8 | 32946 => 1032,
        _ => 1 << 15,
    }
}

/// Refuses a page whose decoded size exceeds what its stored strips or tiles can hold: at
/// most [`max_expansion`] bytes per stored byte (stored bytes counted inside the file), plus
/// 1 MiB. A directory claiming a page of terabytes in a file of kilobytes would otherwise
/// have a slice buffer sized from it.
fn check_expansion(
    dec: &mut TiffDecoder,
    path: &Path,
    page: Option<usize>,
    compression: u16,
    l: Layout,
) -> Result<(), InputError> {
    let counts = match dec.find_tag(Tag::StripByteCounts) {
        Ok(Some(v)) => Some(v),
        _ => dec.find_tag(Tag::TileByteCounts).ok().flatten(),
    };
    let stored = counts
        .and_then(|v| v.into_u64_vec().ok())
        .map(|v| v.iter().fold(0u64, |a, &b| a.saturating_add(b)))
        .unwrap_or(0);
    let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(u64::MAX);
    let stored = stored.min(len);
    let most = stored
        .saturating_mul(max_expansion(compression))
        .saturating_add(1 << 20);
    let decoded = l.decoded_bytes() as u64;
    if decoded > most {
        return Err(format_err(
            path,
            format!(
                "{}a {l} page ({decoded} bytes) cannot be decoded from the {stored} bytes its \
                 strips or tiles hold in the file",
                page_prefix(page)
            ),
        ));
    }
    Ok(())
}

/// The layout of the decoder's current page, or why brickcast cannot read it.
fn page_layout(
    dec: &mut TiffDecoder,
    path: &Path,
    page: Option<usize>,
) -> Result<Layout, InputError> {
    guarded(path, page, || page_layout_inner(dec, path, page))
}

fn page_layout_inner(
    dec: &mut TiffDecoder,
    path: &Path,
    page: Option<usize>,
) -> Result<Layout, InputError> {
    let pre = page_prefix(page);
    let err = |e| tiff_err(path, page, e);
    let (width, height) = dec.dimensions().map_err(err)?;
    let color = dec.colortype().map_err(err)?;
    match color {
        ColorType::Gray(8 | 16 | 32 | 64) => {}
        ColorType::Multiband {
            bit_depth: 8 | 16 | 32 | 64,
            num_samples: 1,
        } => {}
        ColorType::Gray(b) => {
            return Err(unsupported(
                path,
                format!("{pre}{b}-bit samples (brickcast reads 8-, 16-, 32- and 64-bit grey)"),
            ));
        }
        c => {
            return Err(unsupported(
                path,
                format!(
                    "{pre}{c:?} pixels: brickcast reads one grey channel (split the channels \
                     into separate files first)"
                ),
            ));
        }
    }
    let compression = dec
        .find_tag_unsigned::<u16>(Tag::Compression)
        .map_err(err)?
        .unwrap_or(1);
    if let Some(name) = unread_compression(compression) {
        return Err(unsupported(
            path,
            format!(
                "{pre}{name} compression (TIFF compression {compression}) is not read: brickcast \
                 decodes uncompressed, PackBits, LZW, deflate and zstd pages (the `tiff` crate \
                 has no {name} decoder); re-save the file with one of those, e.g. tifffile's \
                 compression='zstd'"
            ),
        ));
    }
    for (tag, side, name) in [
        (Tag::TileWidth, width, "wide"),
        (Tag::TileLength, height, "long"),
    ] {
        if let Some(t) = dec.find_tag_unsigned::<u64>(tag).map_err(err)? {
            if t > (side as u64).max(MAX_TILE_SIDE) {
                return Err(format_err(
                    path,
                    format!("{pre}tiles {t} samples {name} for a page of {width}x{height}"),
                ));
            }
        }
    }
    let layout = dec.image_buffer_layout().map_err(err)?;
    if layout.planes != 1 {
        return Err(unsupported(
            path,
            format!(
                "{pre}{} sample planes: brickcast reads one grey channel",
                layout.planes
            ),
        ));
    }
    let sample = match layout.sample_type {
        Some(DecodingSampleType::U8) => Decoded::Plain(SampleType::U8),
        Some(DecodingSampleType::I8) => Decoded::Plain(SampleType::I8),
        Some(DecodingSampleType::U16) => Decoded::Plain(SampleType::U16),
        Some(DecodingSampleType::I16) => Decoded::Plain(SampleType::I16),
        Some(DecodingSampleType::U32) => Decoded::Plain(SampleType::U32),
        Some(DecodingSampleType::I32) => Decoded::Plain(SampleType::I32),
        Some(DecodingSampleType::U64) => Decoded::Plain(SampleType::U64),
        Some(DecodingSampleType::I64) => Decoded::Plain(SampleType::I64),
        Some(DecodingSampleType::F16) => Decoded::F16,
        Some(DecodingSampleType::F32) => Decoded::Plain(SampleType::F32),
        Some(DecodingSampleType::F64) => Decoded::Plain(SampleType::F64),
        None => {
            return Err(unsupported(
                path,
                format!(
                    "{pre}sample format {:?} of {} bits",
                    layout.sample_format,
                    color.bit_depth()
                ),
            ));
        }
    };
    let l = Layout {
        width,
        height,
        sample,
    };
    if width == 0 || height == 0 {
        return Err(InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::ZeroDim(width as u64, height as u64, 1),
        });
    }
    if let Some(&d) = [width, height].iter().find(|&&d| d as u64 > MAX_DIM) {
        return Err(InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::TooLarge(d as u64),
        });
    }
    check_expansion(dec, path, page, compression, l)?;
    if layout.len != l.decoded_bytes() {
        return Err(format_err(
            path,
            format!(
                "{pre}decodes to {} bytes, not the {} of a {l} page",
                layout.len,
                l.decoded_bytes()
            ),
        ));
    }
    Ok(l)
}

/// Whether the current page is a reduced-resolution copy or a mask (NewSubfileType bits 0 and
/// 2), which is not a slice of the volume.
fn is_auxiliary(dec: &mut TiffDecoder) -> bool {
    matches!(dec.find_tag_unsigned::<u32>(Tag::NewSubfileType), Ok(Some(t)) if t & 0b101 != 0)
}

/// The ImageDescription of the current page, if it has one as text.
fn description(dec: &mut TiffDecoder) -> Option<String> {
    match dec.find_tag(Tag::ImageDescription) {
        Ok(Some(v)) => v.into_string().ok(),
        _ => None,
    }
}

/// A resolution tag of the current page as a number (pixels per unit).
fn resolution(dec: &mut TiffDecoder, tag: Tag) -> Option<f64> {
    use ::tiff::decoder::ifd::Value;
    match dec.find_tag(tag).ok().flatten()? {
        Value::Rational(n, d) if d != 0 => Some(n as f64 / d as f64),
        Value::Float(v) => Some(v as f64),
        Value::Double(v) => Some(v),
        _ => None,
    }
}

/// The plane layout and spacing the current (first) page's ImageDescription gives: OME-XML,
/// or an ImageJ description; `None` for any other description, or none.
fn image_metadata(dec: &mut TiffDecoder, path: &Path) -> Result<Option<ome::Ome>, InputError> {
    let Some(d) = guarded(path, None, || Ok(description(dec)))? else {
        return Ok(None);
    };
    if let Some(o) = ome::parse(&d).map_err(|e| format_err(path, e))? {
        return Ok(Some(o));
    }
    let (x, y) = guarded(path, None, || {
        Ok((
            resolution(dec, Tag::XResolution),
            resolution(dec, Tag::YResolution),
        ))
    })?;
    ome::imagej(&d, x, y).map_err(|e| format_err(path, e))
}

/// The next directory of the chain (page `page`, counted from 0).
fn next_page(dec: &mut TiffDecoder, path: &Path, page: usize) -> Result<(), InputError> {
    guarded(path, Some(page), || {
        dec.next_image().map_err(|e| tiff_err(path, Some(page), e))
    })
}

/// Widens IEEE half floats to f32 (exactly: every f16 is an f32), little-endian.
pub(crate) fn f16_to_f32(h: u16) -> f32 {
    let sign = ((h >> 15) as u32) << 31;
    let exp = ((h >> 10) & 0x1f) as u32;
    let frac = (h & 0x3ff) as u32;
    let bits = match (exp, frac) {
        (0, 0) => sign,
        (0, f) => {
            // Subnormal: value f × 2^-24, normalised for f32.
            let v = f as f32 * (1.0 / (1u32 << 24) as f32);
            return if sign != 0 { -v } else { v };
        }
        (31, 0) => sign | 0x7f80_0000,
        (31, f) => sign | 0x7f80_0000 | (f << 13),
        (e, f) => sign | ((e + 127 - 15) << 23) | (f << 13),
    };
    f32::from_bits(bits)
}

/// Decodes the current page into `buf` (one slice of little-endian samples of
/// `layout.sample.sample()`).
fn read_page(
    dec: &mut TiffDecoder,
    layout: Layout,
    buf: &mut [u8],
    scratch: &mut Vec<u8>,
    path: &Path,
    page: Option<usize>,
) -> Result<(), InputError> {
    guarded(path, page, || {
        let err = |e| tiff_err(path, page, e);
        match layout.sample {
            Decoded::F16 => {
                scratch.resize(layout.decoded_bytes(), 0);
                dec.read_image_bytes(scratch).map_err(err)?;
                for (out, h) in buf.chunks_exact_mut(4).zip(scratch.chunks_exact(2)) {
                    let h = u16::from_ne_bytes([h[0], h[1]]);
                    out.copy_from_slice(&f16_to_f32(h).to_le_bytes());
                }
            }
            Decoded::Plain(s) => {
                dec.read_image_bytes(buf).map_err(err)?;
                // The decoder writes samples in the host's byte order; slices are little-endian.
                if cfg!(target_endian = "big") && s.size() > 1 {
                    for v in buf.chunks_exact_mut(s.size()) {
                        v.reverse();
                    }
                }
            }
        }
        Ok(())
    })
}

/// Spacing from the OME-XML where it has one, else from `--spacing`, else 1; checked positive.
fn spacing(
    path: &Path,
    ome: Option<[Option<f64>; 3]>,
    opts: &InputOptions,
) -> Result<[f64; 3], InputError> {
    let given = opts.raw.spacing;
    let mut s = [1.0; 3];
    for (i, v) in s.iter_mut().enumerate() {
        if let Some(x) = ome.and_then(|o| o[i]).or(given.map(|g| g[i])) {
            *v = x;
        }
    }
    if s.iter().any(|v| !v.is_finite() || *v <= 0.0) {
        return Err(InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::Spacing(s[0], s[1], s[2]),
        });
    }
    Ok(s)
}

/// Whether `--dtype f32` accepted rounding (any other `--dtype` is ignored: the file's
/// directories give the type).
fn rounding(opts: &InputOptions) -> Rounding {
    HeaderOptions::from_raw(&opts.raw).rounding
}

/// The pages of a multi-page TIFF as raw samples, before conversion.
pub struct TiffPages {
    path: PathBuf,
    meta: SampleMeta,
    layout: Layout,
    dec: TiffDecoder,
    /// The page index (in the file's directory chain) of each z-slice, increasing.
    pages: Vec<usize>,
    /// The page the decoder is on.
    current: usize,
    next: usize,
    scratch: Vec<u8>,
}

/// A multi-page TIFF (BigTIFF, OME-TIFF) read page by page and converted to stored voxels by
/// the rule of [`brickcast_store::sample`].
pub struct TiffSource {
    inner: Converted<TiffPages>,
}

impl TiffSource {
    /// The type of the file's samples (before conversion).
    pub fn sample_type(&self) -> SampleType {
        self.inner.conversion().from
    }
}

/// Opens one TIFF file: every full-resolution page is a z-slice, in file order (for an OME-TIFF
/// with channels or time points, the pages of `opts.channel` and `opts.time`).
pub fn open_tiff(path: &Path, opts: &InputOptions) -> Result<TiffSource, InputError> {
    let rounding = rounding(opts);
    let inner = Converted::open(path, || open_pages(path, opts), Scaling::IDENTITY, rounding)?;
    Ok(TiffSource { inner })
}

fn open_pages(path: &Path, opts: &InputOptions) -> Result<TiffPages, InputError> {
    let mut dec = open_decoder(path)?;
    let ome = image_metadata(&mut dec, path)?;
    // First pass, directories only: which pages are slices, and are they all alike?
    let mut slices: Vec<usize> = Vec::new();
    let mut first: Option<Layout> = None;
    let mut page = 0usize;
    loop {
        if !guarded(path, Some(page), || Ok(is_auxiliary(&mut dec)))? {
            let l = page_layout(&mut dec, path, Some(page))?;
            match first {
                None => first = Some(l),
                Some(f) if f != l => {
                    return Err(format_err(
                        path,
                        format!(
                            "page {} is {l} but page {} is {f}: every page must have the same \
                             size and type",
                            page + 1,
                            slices[0] + 1
                        ),
                    ));
                }
                Some(_) => {}
            }
            slices.push(page);
            if slices.len() as u64 > MAX_DIM {
                return Err(InputError::Geometry {
                    path: path.to_path_buf(),
                    source: GeometryError::TooLarge(slices.len() as u64),
                });
            }
        }
        if !dec.more_images() {
            break;
        }
        page += 1;
        next_page(&mut dec, path, page)?;
    }
    let layout = first.ok_or_else(|| format_err(path, "holds no full-resolution page"))?;
    let mut phys = None;
    if let Some(o) = &ome {
        let (w, h) = (layout.width as u64, layout.height as u64);
        if o.size_x.unwrap_or(w) != w || o.size_y.unwrap_or(h) != h {
            return Err(format_err(
                path,
                format!(
                    "OME-XML says the planes are {}x{}, but the pages are {w}x{h}",
                    o.size_x.unwrap_or(w),
                    o.size_y.unwrap_or(h)
                ),
            ));
        }
        let picked = o
            .planes(
                opts.channel.unwrap_or(0),
                opts.time.unwrap_or(0),
                slices.len(),
            )
            .map_err(|e| format_err(path, e))?;
        slices = picked.into_iter().map(|i| slices[i]).collect();
        phys = Some(o.spacing);
    } else if opts.channel.unwrap_or(0) != 0 || opts.time.unwrap_or(0) != 0 {
        return Err(format_err(
            path,
            "--channel and --time need an OME-TIFF or ImageJ hyperstack; this file has neither",
        ));
    }
    let meta = SampleMeta {
        dims: [
            layout.width as u64,
            layout.height as u64,
            slices.len() as u64,
        ],
        sample: layout.sample.sample(),
        spacing: spacing(path, phys, opts)?,
        origin: [0.0; 3],
    };
    check_bytes(path, &meta)?;
    Ok(TiffPages {
        path: path.to_path_buf(),
        meta,
        layout,
        dec: open_decoder(path)?,
        pages: slices,
        current: 0,
        next: 0,
        scratch: Vec::new(),
    })
}

/// Checks the volume's byte count does not overflow.
fn check_bytes(path: &Path, meta: &SampleMeta) -> Result<(), InputError> {
    let [x, y, z] = meta.dims;
    x.checked_mul(y)
        .and_then(|v| v.checked_mul(z))
        .and_then(|v| v.checked_mul(meta.sample.size() as u64))
        .map(|_| ())
        .ok_or_else(|| InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::Overflow(x, y, z),
        })
}

impl SampleSource for TiffPages {
    fn sample_meta(&self) -> &SampleMeta {
        &self.meta
    }

    fn read_samples(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let Some(&target) = self.pages.get(self.next) else {
            return Err(format_err(&self.path, "read past the last page"));
        };
        while self.current < target {
            self.current += 1;
            next_page(&mut self.dec, &self.path, self.current)?;
        }
        // The file may have changed since it was checked: check the page again.
        let l = page_layout(&mut self.dec, &self.path, Some(target))?;
        if l != self.layout {
            return Err(format_err(
                &self.path,
                format!(
                    "page {} is now {l}, not {}: the file changed while being read",
                    target + 1,
                    self.layout
                ),
            ));
        }
        read_page(
            &mut self.dec,
            self.layout,
            buf,
            &mut self.scratch,
            &self.path,
            Some(target),
        )?;
        self.next += 1;
        Ok(())
    }
}

impl VolumeSource for TiffSource {
    fn meta(&self) -> &VolumeMeta {
        self.inner.meta()
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        self.inner.read_slice(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::f16_to_f32;

    #[test]
    fn half_floats_widen_exactly() {
        assert_eq!(f16_to_f32(0x0000), 0.0);
        assert!(f16_to_f32(0x8000).is_sign_negative());
        assert_eq!(f16_to_f32(0x3c00), 1.0);
        assert_eq!(f16_to_f32(0xc000), -2.0);
        assert_eq!(f16_to_f32(0x7bff), 65504.0);
        assert_eq!(f16_to_f32(0x0001), 2f32.powi(-24));
        assert_eq!(f16_to_f32(0x03ff), 1023.0 * 2f32.powi(-24));
        assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
        assert_eq!(f16_to_f32(0x7c00), f32::INFINITY);
        assert_eq!(f16_to_f32(0xfc00), f32::NEG_INFINITY);
        assert!(f16_to_f32(0x7e00).is_nan());
    }
}
