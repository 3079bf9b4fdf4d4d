//! TIFF input through the `tiff` crate: one multi-page TIFF, BigTIFF or OME-TIFF file
//! ([`open_tiff`]), or a stack of single-slice TIFF files, a directory of them or a glob
//! pattern, in natural sort order ([`open_tiff_stack`]).
//!
//! Every page (or file) is one z-slice of one grey channel: 8-bit unsigned or signed (signed
//! bytes are widened to i16, which holds them exactly), 16-bit unsigned or signed, or 32-bit
//! float; uncompressed, PackBits, LZW or deflate, with or without a predictor, in strips or
//! tiles — whatever the `tiff` crate decodes. Other sample types, several samples per pixel
//! (RGB, grey with alpha, palettes) and pages of different sizes or types are refused with a
//! message naming the file (and the page). Pages marked as reduced-resolution copies or masks
//! (NewSubfileType bits 0 and 2: thumbnails, pyramid levels) are skipped. The pages are
//! checked first, from their directories only; the voxels are then decoded one page at a
//! time, so memory stays at one slice.
//!
//! Spacing comes from the first page's ImageDescription where it gives one — OME-XML
//! (`PhysicalSizeX/Y/Z`), or an ImageJ description (`spacing=` for z, x and y from
//! XResolution/YResolution) — else from `--spacing`, else 1. An OME-TIFF or ImageJ hyperstack
//! with several channels or time points reads the planes of `--channel` and `--time` (default
//! 0), in the OME `DimensionOrder` or ImageJ's channel-slice-frame order.

mod ome;
mod stack;

use std::fs::File;
use std::io::{self, BufReader};
use std::path::{Path, PathBuf};

use ::tiff::decoder::{Decoder, DecodingSampleType, Limits};
use ::tiff::tags::Tag;
use ::tiff::{ColorType, TiffError};
use brickcast_store::VoxelType;
use brickcast_store::{GeometryError, InputError, VolumeMeta, VolumeSource, MAX_DIM};

pub use stack::{natural_cmp, open_tiff_stack, TiffStackSource};

use crate::InputOptions;

type TiffDecoder = Decoder<BufReader<File>>;

/// The sample type of a page.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sample {
    U8,
    I8,
    U16,
    I16,
    F32,
}

impl Sample {
    fn name(self) -> &'static str {
        match self {
            Sample::U8 => "u8",
            Sample::I8 => "i8",
            Sample::U16 => "u16",
            Sample::I16 => "i16",
            Sample::F32 => "f32",
        }
    }

    /// The voxel type the page becomes: the same, except i8, widened to i16.
    fn voxel_type(self) -> VoxelType {
        match self {
            Sample::U8 => VoxelType::U8,
            Sample::U16 => VoxelType::U16,
            Sample::I8 | Sample::I16 => VoxelType::I16,
            Sample::F32 => VoxelType::F32,
        }
    }

    fn bytes(self) -> usize {
        match self {
            Sample::U8 | Sample::I8 => 1,
            Sample::U16 | Sample::I16 => 2,
            Sample::F32 => 4,
        }
    }
}

/// Size and sample type of one page, as its directory gives them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Layout {
    width: u32,
    height: u32,
    sample: Sample,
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

/// Decoder limits: the slice buffers are ours (sized after the dims are checked), so only the
/// size of tag values is bounded — generously, as OME-XML grows with the plane count.
fn limits() -> Limits {
    let mut l = Limits::default();
    l.decoding_buffer_size = usize::MAX;
    l.ifd_value_size = 64 << 20;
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
    match e {
        TiffError::IoError(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
            format_err(path, format!("{pre}truncated TIFF: {e}"))
        }
        TiffError::IoError(e) => format_err(path, format!("{pre}read error: {e}")),
        TiffError::FormatError(e) => format_err(path, format!("{pre}not a valid TIFF: {e}")),
        TiffError::UnsupportedError(e) => unsupported(path, format!("{pre}TIFF: {e}")),
        TiffError::LimitsExceeded => format_err(
            path,
            format!("{pre}a TIFF tag value is larger than the reader allows (64 MiB)"),
        ),
        e => format_err(path, format!("{pre}TIFF: {e}")),
    }
}

/// Opens `path` and reads its first directory.
fn open_decoder(path: &Path) -> Result<TiffDecoder, InputError> {
    let file = File::open(path).map_err(|source| InputError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if file.metadata().map(|m| m.is_dir()).unwrap_or(false) {
        return Err(format_err(path, "is a directory, not a TIFF file"));
    }
    Decoder::new(BufReader::new(file))
        .map(|d| d.with_limits(limits()))
        .map_err(|e| tiff_err(path, None, e))
}

/// The layout of the decoder's current page, or why brickcast cannot read it.
fn page_layout(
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
                format!("{pre}{b}-bit samples (brickcast reads 8-, 16- and 32-bit grey)"),
            ))
        }
        c => {
            return Err(unsupported(
                path,
                format!(
                    "{pre}{c:?} pixels: brickcast reads one grey channel (split the channels \
                     into separate files first)"
                ),
            ))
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
        Some(DecodingSampleType::U8) => Sample::U8,
        Some(DecodingSampleType::I8) => Sample::I8,
        Some(DecodingSampleType::U16) => Sample::U16,
        Some(DecodingSampleType::I16) => Sample::I16,
        Some(DecodingSampleType::F32) => Sample::F32,
        Some(t) => {
            return Err(unsupported(
                path,
                format!(
                    "{pre}{} samples (brickcast reads u8, i8, u16, i16 and f32)",
                    format!("{t:?}").to_ascii_lowercase()
                ),
            ))
        }
        None => {
            return Err(unsupported(
                path,
                format!(
                    "{pre}sample format {:?} of {} bits",
                    layout.sample_format,
                    color.bit_depth()
                ),
            ))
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
    let Some(d) = description(dec) else {
        return Ok(None);
    };
    if let Some(o) = ome::parse(&d).map_err(|e| format_err(path, e))? {
        return Ok(Some(o));
    }
    let (x, y) = (
        resolution(dec, Tag::XResolution),
        resolution(dec, Tag::YResolution),
    );
    ome::imagej(&d, x, y).map_err(|e| format_err(path, e))
}

/// Decodes the current page into `buf` (one slice of little-endian voxels).
fn read_page(
    dec: &mut TiffDecoder,
    layout: Layout,
    buf: &mut [u8],
    scratch: &mut Vec<u8>,
    path: &Path,
    page: Option<usize>,
) -> Result<(), InputError> {
    let err = |e| tiff_err(path, page, e);
    match layout.sample {
        Sample::I8 => {
            scratch.resize(layout.decoded_bytes(), 0);
            dec.read_image_bytes(scratch).map_err(err)?;
            for (out, &b) in buf.chunks_exact_mut(2).zip(scratch.iter()) {
                out.copy_from_slice(&(b as i8 as i16).to_le_bytes());
            }
        }
        s => {
            dec.read_image_bytes(buf).map_err(err)?;
            // The decoder writes samples in the host's byte order; slices are little-endian.
            if cfg!(target_endian = "big") && s.bytes() > 1 {
                for v in buf.chunks_exact_mut(s.bytes()) {
                    v.reverse();
                }
            }
        }
    }
    Ok(())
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

/// A multi-page TIFF (BigTIFF, OME-TIFF) read page by page.
pub struct TiffSource {
    path: PathBuf,
    meta: VolumeMeta,
    layout: Layout,
    dec: TiffDecoder,
    /// The page index (in the file's directory chain) of each z-slice, increasing.
    pages: Vec<usize>,
    /// The page the decoder is on.
    current: usize,
    next: usize,
    scratch: Vec<u8>,
}

/// Opens one TIFF file: every full-resolution page is a z-slice, in file order (for an OME-TIFF
/// with channels or time points, the pages of `opts.channel` and `opts.time`).
pub fn open_tiff(path: &Path, opts: &InputOptions) -> Result<TiffSource, InputError> {
    let mut dec = open_decoder(path)?;
    let ome = image_metadata(&mut dec, path)?;
    // First pass, directories only: which pages are slices, and are they all alike?
    let mut slices: Vec<usize> = Vec::new();
    let mut first: Option<Layout> = None;
    let mut page = 0usize;
    loop {
        if !is_auxiliary(&mut dec) {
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
                    ))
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
        dec.next_image()
            .map_err(|e| tiff_err(path, Some(page), e))?;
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
    let meta = VolumeMeta {
        dims: [
            layout.width as u64,
            layout.height as u64,
            slices.len() as u64,
        ],
        voxel_type: layout.sample.voxel_type(),
        spacing: spacing(path, phys, opts)?,
        origin: [0.0; 3],
    };
    check_bytes(path, &meta)?;
    Ok(TiffSource {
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
fn check_bytes(path: &Path, meta: &VolumeMeta) -> Result<(), InputError> {
    let [x, y, z] = meta.dims;
    x.checked_mul(y)
        .and_then(|v| v.checked_mul(z))
        .and_then(|v| v.checked_mul(meta.voxel_type.size() as u64))
        .map(|_| ())
        .ok_or_else(|| InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::Overflow(x, y, z),
        })
}

impl VolumeSource for TiffSource {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let Some(&target) = self.pages.get(self.next) else {
            return Err(format_err(&self.path, "read past the last page"));
        };
        while self.current < target {
            self.current += 1;
            let p = self.current;
            self.dec
                .next_image()
                .map_err(|e| tiff_err(&self.path, Some(p), e))?;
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
