//! Rendered images and their files: 8-bit PNG (grey or RGBA) and float `.npy`.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::error::RenderError;

/// A float image, row 0 at the top. Grey images have one channel (the composited grey C, or
/// max s for MIP); colour images have four, premultiplied `[C_r, C_g, C_b, A]`; images
/// composited over a background have three (opaque RGB) or one (grey over grey).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub channels: usize,
    pub data: Vec<f32>,
}

/// `round(255·x)` (half away from zero) for x clamped to `[0, 1]`; NaN gives 0. Computed
/// without `f32::round` (a library call on baseline x86-64, most of the cost of converting a
/// large image): for the non-negative `y = 255·x` below 2²³, `y − trunc(y)` is exact, so
/// rounding half away from zero is `trunc(y) + (frac ≥ 0.5)` exactly (a unit test compares it
/// with `round` around every rounding boundary).
#[inline]
pub fn to_u8(x: f32) -> u8 {
    let y = x.clamp(0.0, 1.0) * 255.0;
    let t = y as u32;
    (t + (y - t as f32 >= 0.5) as u32) as u8
}

/// Pixels converted per task of [`Image::to_rgba8`].
const RGBA8_CHUNK: usize = 16 << 10;

/// The one PNG encoder: 8-bit `pixels`, `channels` per pixel (1 grey, 3 RGB, 4 RGBA), as a
/// PNG into `out`, with the settings of every PNG brickcast writes (8 bits, the `png` crate's
/// default compression and filter) — files, the viewer's frames, Python's `to_png`.
pub fn encode_png<W: Write>(
    out: W,
    width: u32,
    height: u32,
    channels: usize,
    pixels: &[u8],
) -> io::Result<()> {
    let mut wr = png_encoder(out, width, height, channels)
        .write_header()
        .map_err(io::Error::other)?;
    wr.write_image_data(pixels).map_err(io::Error::other)?;
    wr.finish().map_err(io::Error::other)
}

/// The encoder [`encode_png`] uses, for writers that add to it (the APNG writer's animation
/// control).
pub fn png_encoder<W: Write>(
    out: W,
    width: u32,
    height: u32,
    channels: usize,
) -> png::Encoder<'static, W> {
    let mut enc = png::Encoder::new(out, width, height);
    enc.set_color(match channels {
        1 => png::ColorType::Grayscale,
        3 => png::ColorType::Rgb,
        _ => png::ColorType::Rgba,
    });
    enc.set_depth(png::BitDepth::Eight);
    enc
}

/// An empty buffer with room for `width · height · channels` elements of `T` (`elem` bytes
/// each), or [`RenderError::ImageMemory`] (not an abort) when it cannot be allocated.
fn try_buffer<T>(
    width: u32,
    height: u32,
    channels: usize,
    elem: usize,
) -> Result<Vec<T>, RenderError> {
    let count = (width as usize)
        .checked_mul(height as usize)
        .and_then(|n| n.checked_mul(channels));
    let bytes = (width as u64)
        .saturating_mul(height as u64)
        .saturating_mul(channels as u64)
        .saturating_mul(elem as u64);
    let fail = || RenderError::ImageMemory {
        width,
        height,
        channels,
        bytes,
    };
    let count = count.ok_or_else(fail)?;
    let mut v = Vec::new();
    v.try_reserve_exact(count).map_err(|_| fail())?;
    Ok(v)
}

impl Image {
    /// A black image. Aborts if the memory cannot be allocated: use [`Image::try_new`] where
    /// the size comes from a user.
    pub fn new(width: u32, height: u32, channels: usize) -> Image {
        Image {
            width,
            height,
            channels,
            data: vec![0.0; width as usize * height as usize * channels],
        }
    }

    /// A black image, or [`RenderError::ImageMemory`] when its `width · height · channels`
    /// floats cannot be allocated.
    pub fn try_new(width: u32, height: u32, channels: usize) -> Result<Image, RenderError> {
        let mut data = try_buffer::<f32>(width, height, channels, 4)?;
        data.resize(width as usize * height as usize * channels, 0.0);
        Ok(Image {
            width,
            height,
            channels,
            data,
        })
    }

    /// 8-bit pixels as written to PNG: grey `round(255·C)`; colour un-premultiplied
    /// `round(255·C/A)` with alpha `round(255·A)` (so compositing over black restores C).
    /// Aborts if the memory cannot be allocated; [`Image::try_to_8bit`] does not.
    pub fn to_8bit(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.data.len());
        self.push_8bit(&mut out);
        out
    }

    /// [`Image::to_8bit`], or [`RenderError::ImageMemory`] when the pixels cannot be
    /// allocated.
    pub fn try_to_8bit(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = try_buffer::<u8>(self.width, self.height, self.channels, 1)?;
        self.push_8bit(&mut out);
        Ok(out)
    }

    fn push_8bit(&self, out: &mut Vec<u8>) {
        if self.channels != 4 {
            // Grey, or opaque RGB over a background: the values themselves.
            out.extend(self.data.iter().map(|&v| to_u8(v)));
            return;
        }
        for p in self.data.chunks_exact(4) {
            let a = p[3];
            for &c in &p[..3] {
                out.push(if a > 0.0 { to_u8(c / a) } else { 0 });
            }
            out.push(to_u8(a));
        }
    }

    /// Writes a PNG, atomically (temporary file, then rename). A `path` that exists and is not
    /// a regular file (a device, a FIFO, a directory) is refused, not replaced.
    pub fn write_png(&self, path: &Path) -> Result<(), RenderError> {
        check_output(path, "image")?;
        let pixels = self.try_to_8bit()?;
        let (w, h, ch) = (self.width, self.height, self.channels);
        atomic_write(path, "image", |f| encode_png(f, w, h, ch, &pixels))
    }

    /// The bytes of the PNG [`Image::write_png`] writes.
    pub fn png_bytes(&self) -> Result<Vec<u8>, RenderError> {
        let pixels = self.try_to_8bit()?;
        let mut out = Vec::new();
        encode_png(&mut out, self.width, self.height, self.channels, &pixels).map_err(|e| {
            RenderError::Png {
                path: "(PNG in memory)".into(),
                what: e.to_string(),
            }
        })?;
        Ok(out)
    }

    /// The 8-bit pixels as RGBA: for RGBA images exactly [`Image::to_8bit`] (the PNG's pixels:
    /// colour un-premultiplied, `round(255·C/A)`), grey g as (g, g, g, 255), RGB with alpha 255.
    /// In parallel chunks on the current rayon pool: on a large image this conversion costs as
    /// much as a cached frame.
    pub fn to_rgba8(&self) -> Vec<u8> {
        use rayon::prelude::*;
        let ch = self.channels;
        let pixels = self.data.len() / ch.max(1);
        let mut out = vec![0u8; pixels * 4];
        let convert = |out: &mut [u8], data: &[f32]| {
            for (o, p) in out.chunks_exact_mut(4).zip(data.chunks_exact(ch)) {
                match ch {
                    4 => {
                        let a = p[3];
                        for k in 0..3 {
                            o[k] = if a > 0.0 { to_u8(p[k] / a) } else { 0 };
                        }
                        o[3] = to_u8(a);
                    }
                    3 => {
                        o[0] = to_u8(p[0]);
                        o[1] = to_u8(p[1]);
                        o[2] = to_u8(p[2]);
                        o[3] = 255;
                    }
                    _ => {
                        let g = to_u8(p[0]);
                        o.copy_from_slice(&[g, g, g, 255]);
                    }
                }
            }
        };
        if pixels <= RGBA8_CHUNK {
            convert(&mut out, &self.data);
        } else {
            out.par_chunks_mut(4 * RGBA8_CHUNK)
                .zip(self.data.par_chunks(ch * RGBA8_CHUNK))
                .for_each(|(o, d)| convert(o, d));
        }
        out
    }

    /// Writes the float image as NumPy `.npy` (`<f4`, shape `(H, W)` or `(H, W, 4)`),
    /// atomically; like [`Image::write_png`], refuses a `path` that is not a regular file.
    pub fn write_npy(&self, path: &Path) -> Result<(), RenderError> {
        check_output(path, ".npy image")?;
        let shape = if self.channels == 1 {
            format!("({}, {})", self.height, self.width)
        } else {
            format!("({}, {}, {})", self.height, self.width, self.channels)
        };
        let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
        // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let data = &self.data;
        atomic_write(path, ".npy image", |f| {
            f.write_all(b"\x93NUMPY\x01\x00")?;
            f.write_all(&(header.len() as u16).to_le_bytes())?;
            f.write_all(header.as_bytes())?;
            for v in data {
                f.write_all(&v.to_le_bytes())?;
            }
            Ok(())
        })
    }
}

/// `path` can take the output `what` (see [`brickcast_store::check_output`]).
fn check_output(path: &Path, what: &str) -> Result<(), RenderError> {
    brickcast_store::check_output(path, what).map_err(|e| RenderError::Output {
        path: path.to_path_buf(),
        source: e.into_io(),
    })
}

/// Writes through `body` to a temporary file beside `path`, then renames it over `path` (after
/// checking again that `path` is not a special file: it may have become one meanwhile).
fn atomic_write(
    path: &Path,
    what: &str,
    body: impl FnOnce(&mut BufWriter<&fs::File>) -> io::Result<()>,
) -> Result<(), RenderError> {
    let err = |e: io::Error| RenderError::Output {
        path: path.to_path_buf(),
        source: e,
    };
    let tmp = brickcast_store::AtomicFile::create(path).map_err(err)?;
    {
        let mut w = BufWriter::new(tmp.file());
        body(&mut w).map_err(err)?;
        w.flush().map_err(err)?;
    }
    tmp.commit_with(|| check_output(path, what), err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fast `to_u8` is `round(255·x)` exactly: at every float around each rounding
    /// boundary (k + 0.5)/255, over a sweep of [-0.5, 1.5], and at the special values.
    #[test]
    fn to_u8_rounds_as_round_does() {
        let slow = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
        for x in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            0.0,
            1.0,
            2.0,
            -1.0,
        ] {
            assert_eq!(to_u8(x), slow(x), "{x}");
        }
        for k in 0..=255u32 {
            let mid = (k as f32 + 0.5) / 255.0;
            for d in -2000i32..=2000 {
                let x = f32::from_bits((mid.to_bits() as i32 + d) as u32);
                assert_eq!(to_u8(x), slow(x), "{x:e}");
            }
        }
        let (lo, hi) = ((-0.5f32).to_bits(), 1.5f32.to_bits());
        for b in (0..hi).step_by(997).chain((1u32 << 31..lo).step_by(997)) {
            let x = f32::from_bits(b);
            assert_eq!(to_u8(x), slow(x), "{x:e}");
        }
    }

    #[test]
    fn rgba8_is_the_pngs_pixels_widened_to_rgba() {
        for ch in [1usize, 3, 4] {
            let n = RGBA8_CHUNK + 7;
            let mut image = Image::new(n as u32, 1, ch);
            for (i, v) in image.data.iter_mut().enumerate() {
                *v = ((i * 37) % 101) as f32 / 100.0;
            }
            if ch == 4 {
                for p in image.data.chunks_exact_mut(4) {
                    for k in 0..3 {
                        p[k] *= p[3];
                    }
                }
            }
            let png = image.to_8bit();
            let rgba = image.to_rgba8();
            for (o, p) in rgba.chunks_exact(4).zip(png.chunks_exact(ch)) {
                let want = match ch {
                    1 => [p[0], p[0], p[0], 255],
                    3 => [p[0], p[1], p[2], 255],
                    _ => [p[0], p[1], p[2], p[3]],
                };
                assert_eq!(o, want);
            }
        }
    }

    #[test]
    fn try_new_refuses_an_image_too_large_to_allocate() {
        let e = Image::try_new(u32::MAX, u32::MAX, 4).unwrap_err();
        assert!(
            matches!(
                e,
                RenderError::ImageMemory {
                    width: u32::MAX,
                    channels: 4,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("cannot allocate"), "{e}");
        let img = Image::try_new(3, 2, 4).unwrap();
        assert_eq!(img, Image::new(3, 2, 4));
    }

    #[test]
    fn try_to_8bit_matches_to_8bit() {
        let mut img = Image::new(2, 1, 4);
        img.data = vec![0.25, 0.5, 0.0, 0.5, 0.3, 0.3, 0.3, 0.0];
        assert_eq!(img.try_to_8bit().unwrap(), img.to_8bit());
        assert_eq!(img.to_8bit(), vec![128, 255, 0, 128, 0, 0, 0, 0]);
        let mut grey = Image::new(3, 1, 1);
        grey.data = vec![0.0, 0.5, 2.0];
        assert_eq!(grey.try_to_8bit().unwrap(), vec![0, 128, 255]);
    }

    #[test]
    fn writing_over_a_device_is_refused_and_leaves_it_alone() {
        let img = Image::new(2, 2, 1);
        for e in [
            img.write_png(Path::new("/dev/null")).unwrap_err(),
            img.write_npy(Path::new("/dev/null")).unwrap_err(),
        ] {
            assert!(e.to_string().contains("character device"), "{e}");
        }
        let meta = fs::metadata("/dev/null").unwrap();
        assert!(!meta.is_file(), "/dev/null became a regular file");
    }
}
