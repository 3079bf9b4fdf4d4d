//! Frames as bytes: the exact frame as the PNG `brickcast render` writes (same pixels, same
//! encoder settings), coarse frames as JPEG composited over black.

use brickcast_render::{to_u8, Image};

/// The PNG of `image`: the bytes of the file [`Image::write_png`] writes (the library's one
/// encoder).
pub fn png(image: &Image) -> Result<Vec<u8>, String> {
    image.png_bytes().map_err(|e| e.to_string())
}

/// A JPEG of `image` over black (the page's background): grey stays one channel, colour
/// (premultiplied) is taken as it is, alpha dropped.
pub fn jpeg(image: &Image, quality: u8) -> Result<Vec<u8>, String> {
    let (w, h) = (
        u16::try_from(image.width).map_err(|_| "image too wide for JPEG")?,
        u16::try_from(image.height).map_err(|_| "image too tall for JPEG")?,
    );
    let (pixels, colour): (Vec<u8>, _) = match image.channels {
        1 => (
            image.data.iter().map(|&v| to_u8(v)).collect(),
            jpeg_encoder::ColorType::Luma,
        ),
        3 => (
            image.data.iter().map(|&v| to_u8(v)).collect(),
            jpeg_encoder::ColorType::Rgb,
        ),
        _ => (
            image
                .data
                .chunks_exact(4)
                .flat_map(|p| [to_u8(p[0]), to_u8(p[1]), to_u8(p[2])])
                .collect(),
            jpeg_encoder::ColorType::Rgb,
        ),
    };
    let mut out = Vec::new();
    jpeg_encoder::Encoder::new(&mut out, quality)
        .encode(&pixels, w, h, colour)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_bytes_equal_the_file_write_png_writes() {
        let mut image = Image::new(5, 3, 4);
        for (i, v) in image.data.iter_mut().enumerate() {
            *v = (i % 7) as f32 / 7.0 * 0.5;
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        image.write_png(&path).unwrap();
        assert_eq!(png(&image).unwrap(), std::fs::read(&path).unwrap());
        let j = jpeg(&image, 80).unwrap();
        assert_eq!(&j[..2], &[0xff, 0xd8]);
        let grey = Image::new(4, 4, 1);
        assert_eq!(&jpeg(&grey, 80).unwrap()[..2], &[0xff, 0xd8]);
    }
}
