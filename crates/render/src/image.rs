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

/// `round(255·x)` for x clamped to `[0, 1]`.
pub fn to_u8(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0).round() as u8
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
        atomic_write(path, "image", |f| {
            let mut enc = png::Encoder::new(f, w, h);
            enc.set_color(match ch {
                1 => png::ColorType::Grayscale,
                3 => png::ColorType::Rgb,
                _ => png::ColorType::Rgba,
            });
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().map_err(io::Error::other)?;
            wr.write_image_data(&pixels).map_err(io::Error::other)?;
            wr.finish().map_err(io::Error::other)
        })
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
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".partial")
        .tempfile_in(dir)
        .map_err(err)?;
    {
        let mut w = BufWriter::new(tmp.as_file());
        body(&mut w).map_err(err)?;
        w.flush().map_err(err)?;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(fs::Permissions::from_mode(0o644))
            .map_err(err)?;
    }
    check_output(path, what)?;
    tmp.persist(path).map_err(|e| err(e.error))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
