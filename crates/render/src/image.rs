//! Rendered images and their files: 8-bit PNG (grey or RGBA) and float `.npy`.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::error::RenderError;

/// A float image, row 0 at the top. Grey images have one channel (the composited grey C, or
/// max s for MIP); colour images have four, premultiplied `[C_r, C_g, C_b, A]`.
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

impl Image {
    pub fn new(width: u32, height: u32, channels: usize) -> Image {
        Image {
            width,
            height,
            channels,
            data: vec![0.0; width as usize * height as usize * channels],
        }
    }

    /// 8-bit pixels as written to PNG: grey `round(255·C)`; colour un-premultiplied
    /// `round(255·C/A)` with alpha `round(255·A)` (so compositing over black restores C).
    pub fn to_8bit(&self) -> Vec<u8> {
        if self.channels == 1 {
            return self.data.iter().map(|&v| to_u8(v)).collect();
        }
        let mut out = Vec::with_capacity(self.data.len());
        for p in self.data.chunks_exact(4) {
            let a = p[3];
            for &c in &p[..3] {
                out.push(if a > 0.0 { to_u8(c / a) } else { 0 });
            }
            out.push(to_u8(a));
        }
        out
    }

    /// Writes a PNG, atomically (temporary file, then rename).
    pub fn write_png(&self, path: &Path) -> Result<(), RenderError> {
        let pixels = self.to_8bit();
        let (w, h, ch) = (self.width, self.height, self.channels);
        atomic_write(path, |f| {
            let mut enc = png::Encoder::new(f, w, h);
            enc.set_color(if ch == 1 {
                png::ColorType::Grayscale
            } else {
                png::ColorType::Rgba
            });
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().map_err(io::Error::other)?;
            wr.write_image_data(&pixels).map_err(io::Error::other)?;
            wr.finish().map_err(io::Error::other)
        })
    }

    /// Writes the float image as NumPy `.npy` (`<f4`, shape `(H, W)` or `(H, W, 4)`).
    pub fn write_npy(&self, path: &Path) -> Result<(), RenderError> {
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
        atomic_write(path, |f| {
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

/// Writes through `body` to a temporary file beside `path`, then renames it over `path`.
fn atomic_write(
    path: &Path,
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
    tmp.persist(path).map_err(|e| err(e.error))?;
    Ok(())
}
