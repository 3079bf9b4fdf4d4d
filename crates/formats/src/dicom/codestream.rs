//! Checks of one compressed frame before a decoder sees it, so that no decoder allocates from
//! a size in the file or indexes past its input: the RLE header and segments, the JPEG frame
//! header (SOF), the JPEG 2000 image size (SIZ). Each must agree with the image's declared
//! shape; a frame that does not is refused in one line.

use super::syntax::{Family, NO_12_BIT_JPEG};

/// What the header of the series declared for each frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct Shape {
    pub rows: u16,
    pub cols: u16,
    pub bytes_per_sample: usize,
}

impl Shape {
    fn pixels(&self) -> usize {
        self.rows as usize * self.cols as usize
    }
}

/// Checks the first fragment of a frame (its whole data, for RLE) against `shape`.
pub(super) fn check_frame(family: Family, data: &[u8], shape: Shape) -> Result<(), String> {
    match family {
        Family::Native => Ok(()),
        Family::Rle => check_rle(data, shape),
        Family::Jpeg => check_jpeg(data, shape),
        Family::Jpeg2000 => check_j2k(data, shape),
    }
}

fn le32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn be16(b: &[u8], at: usize) -> usize {
    u16::from_be_bytes([b[at], b[at + 1]]) as usize
}

fn be32(b: &[u8], at: usize) -> u64 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]) as u64
}

/// RLE Lossless (PS3.5 Annex G): a 64-byte header of a segment count (one segment per byte of
/// a sample: 1, 2 or 4 here) and 15 offsets, increasing, inside the fragment; each segment
/// must decode to at least rows × cols bytes.
pub(super) fn check_rle(frag: &[u8], shape: Shape) -> Result<(), String> {
    rle_segments(frag, shape).map(|_| ())
}

/// Decodes a checked RLE frame into little-endian samples: segment `i` holds byte `i` of
/// every sample, most significant first. Nothing is allocated beyond the frame's size.
pub(super) fn decode_rle(frag: &[u8], shape: Shape, out: &mut Vec<u8>) -> Result<(), String> {
    let segs = rle_segments(frag, shape)?;
    let (px, bps) = (shape.pixels(), shape.bytes_per_sample);
    out.clear();
    out.resize(px * bps, 0);
    for (i, seg) in segs.iter().enumerate() {
        // Segment i (most significant first) is byte bps − 1 − i of each little-endian sample.
        let byte = bps - 1 - i;
        let mut dst = out.iter_mut().skip(byte).step_by(bps).take(px);
        let mut put = |v: u8| {
            if let Some(d) = dst.next() {
                *d = v;
            }
        };
        let mut at = 0;
        let mut n = 0;
        while at < seg.len() && n < px {
            let h = seg[at] as i8;
            at += 1;
            if h >= 0 {
                let len = (h as usize + 1).min(seg.len() - at);
                seg[at..at + len].iter().for_each(|&v| put(v));
                n += len;
                at += len;
            } else if h != -128 && at < seg.len() {
                let len = (1 - h as isize) as usize;
                (0..len).for_each(|_| put(seg[at]));
                n += len;
                at += 1;
            }
        }
    }
    Ok(())
}

/// The segments of an RLE frame, checked.
fn rle_segments(frag: &[u8], shape: Shape) -> Result<Vec<&[u8]>, String> {
    if frag.len() < 64 {
        return Err(format!(
            "RLE fragment of {} bytes is shorter than its 64-byte header",
            frag.len()
        ));
    }
    let n = le32(frag, 0) as usize;
    if !(1..=15).contains(&n) {
        return Err(format!(
            "RLE header gives {n} segments (a frame has 1 to 15)"
        ));
    }
    if n != shape.bytes_per_sample {
        return Err(format!(
            "RLE header gives {n} segments, but {} bytes per sample need {}",
            shape.bytes_per_sample, shape.bytes_per_sample
        ));
    }
    let mut offsets: Vec<usize> = (0..n).map(|i| le32(frag, 4 + 4 * i) as usize).collect();
    offsets.push(frag.len());
    if offsets[0] != 64 {
        return Err(format!(
            "RLE header gives segment 1 at offset {}, not 64 (after the header)",
            offsets[0]
        ));
    }
    for i in 0..n {
        let (a, b) = (offsets[i], offsets[i + 1]);
        if b <= a || b > frag.len() {
            return Err(format!(
                "RLE header gives segment {} at bytes {a}..{b} of a {}-byte fragment: offsets \
                 must increase inside the fragment",
                i + 1,
                frag.len()
            ));
        }
        let got = packbits_len(&frag[a..b], shape.pixels());
        if got < shape.pixels() {
            return Err(format!(
                "RLE segment {} decodes to {got} bytes, not the {} of {}x{} pixels",
                i + 1,
                shape.pixels(),
                shape.cols,
                shape.rows
            ));
        }
    }
    Ok(offsets.windows(2).map(|w| &frag[w[0]..w[1]]).collect())
}

/// How many bytes a PackBits segment decodes to, counting no further than `cap`.
fn packbits_len(seg: &[u8], cap: usize) -> usize {
    let (mut i, mut n) = (0usize, 0usize);
    while i < seg.len() && n < cap {
        let h = seg[i] as i8;
        i += 1;
        if h >= 0 {
            let len = (h as usize + 1).min(seg.len() - i);
            n += len;
            i += len;
        } else if h != -128 {
            if i >= seg.len() {
                break;
            }
            n += (1 - h as isize) as usize;
            i += 1;
        }
    }
    n
}

/// JPEG (ITU T.81, and JPEG-LS's SOF55): the frame header's precision, lines, samples per
/// line and components, found by walking the marker segments from SOI.
pub(super) fn check_jpeg(data: &[u8], shape: Shape) -> Result<(), String> {
    if data.len() < 4 || data[0] != 0xFF || data[1] != 0xD8 {
        return Err("JPEG frame does not start with an SOI marker".into());
    }
    let mut at = 2;
    loop {
        // Fill bytes (0xFF) may precede a marker.
        while at < data.len() && data[at] == 0xFF && data.get(at + 1) == Some(&0xFF) {
            at += 1;
        }
        if at + 4 > data.len() || data[at] != 0xFF {
            return Err("JPEG frame has no frame header (SOF) before its data ends".into());
        }
        let marker = data[at + 1];
        let len = be16(data, at + 2);
        let sof = matches!(marker, 0xC0..=0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF | 0xF7);
        if sof {
            if len < 8 || at + 2 + len > data.len() {
                return Err("JPEG frame header (SOF) is cut short".into());
            }
            let p = data[at + 4] as u16;
            let (y, x, nf) = (be16(data, at + 5), be16(data, at + 7), data[at + 9]);
            let dct = !matches!(marker, 0xC3 | 0xC7 | 0xCB | 0xCF | 0xF7);
            if dct && p > 8 {
                return Err(NO_12_BIT_JPEG.into());
            }
            if (y, x) != (shape.rows as usize, shape.cols as usize) || nf != 1 {
                return Err(format!(
                    "JPEG frame header gives {x}x{y} pixels of {nf} components, not the \
                     {}x{} grey pixels of the image",
                    shape.cols, shape.rows
                ));
            }
            if p as usize > 8 * shape.bytes_per_sample {
                return Err(format!(
                    "JPEG frame header gives a precision of {p} bits, more than the {} bits \
                     allocated",
                    8 * shape.bytes_per_sample
                ));
            }
            return Ok(());
        }
        if matches!(marker, 0xD9 | 0xDA) {
            return Err("JPEG frame has no frame header (SOF) before its scan".into());
        }
        if (0xD0..=0xD7).contains(&marker) || marker == 0x01 {
            at += 2;
        } else {
            at += 2 + len;
        }
    }
}

/// Most tiles a JPEG 2000 frame may have (a 65536² image in 256² tiles).
const MAX_J2K_TILES: u64 = 65536;

/// JPEG 2000: the code stream (or a JP2 file's `jp2c` box) must start with SOC and SIZ, whose
/// image size and component count are the image's.
pub(super) fn check_j2k(data: &[u8], shape: Shape) -> Result<(), String> {
    let cs = if data.starts_with(&[0, 0, 0, 0x0C, b'j', b'P', b' ', b' ']) {
        jp2_codestream(data).ok_or("JPEG 2000 file (JP2) without a code stream box")?
    } else {
        data
    };
    if cs.len() < 4 || cs[..4] != [0xFF, 0x4F, 0xFF, 0x51] {
        return Err("JPEG 2000 frame does not start with the SOC and SIZ markers".into());
    }
    if cs.len() < 4 + 38 + 3 {
        return Err("JPEG 2000 image header (SIZ) is cut short".into());
    }
    let s = &cs[4..];
    let (xsiz, ysiz, xo, yo) = (be32(s, 4), be32(s, 8), be32(s, 12), be32(s, 16));
    let comps = be16(s, 36);
    let (w, h) = (xsiz.saturating_sub(xo), ysiz.saturating_sub(yo));
    if (w, h) != (shape.cols as u64, shape.rows as u64) || comps != 1 {
        return Err(format!(
            "JPEG 2000 image header gives {w}x{h} pixels of {comps} components, not the {}x{} \
             grey pixels of the image",
            shape.cols, shape.rows
        ));
    }
    let prec = (s[38] & 0x7F) as usize + 1;
    if prec > 8 * shape.bytes_per_sample {
        return Err(format!(
            "JPEG 2000 image header gives a precision of {prec} bits, more than the {} bits \
             allocated",
            8 * shape.bytes_per_sample
        ));
    }
    // Tiles: a tile size of 0, or tiles so small that the decoder's per-tile structures
    // outweigh the image, are refused.
    let (xt, yt, xto, yto) = (be32(s, 20), be32(s, 24), be32(s, 28), be32(s, 32));
    if xt == 0 || yt == 0 {
        return Err("JPEG 2000 image header gives a tile size of 0".into());
    }
    let tiles = xsiz
        .saturating_sub(xto)
        .div_ceil(xt)
        .saturating_mul(ysiz.saturating_sub(yto).div_ceil(yt));
    if tiles > MAX_J2K_TILES {
        return Err(format!(
            "JPEG 2000 image header gives {tiles} tiles of {xt}x{yt} (brickcast reads up to \
             {MAX_J2K_TILES})"
        ));
    }
    Ok(())
}

/// The contents of the `jp2c` box of a JP2 file.
fn jp2_codestream(data: &[u8]) -> Option<&[u8]> {
    let mut at = 0usize;
    while at + 8 <= data.len() {
        let len = be32(data, at) as usize;
        let kind = &data[at + 4..at + 8];
        let (head, end) = match len {
            0 => (8, data.len()),
            1 if at + 16 <= data.len() => {
                let l = u64::from_be_bytes(data[at + 8..at + 16].try_into().ok()?);
                (16, at.checked_add(usize::try_from(l).ok()?)?)
            }
            l if l >= 8 => (8, at.checked_add(l)?),
            _ => return None,
        };
        if kind == b"jp2c" {
            return data.get(at + head..end.min(data.len()));
        }
        if end <= at {
            return None;
        }
        at = end;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHAPE: Shape = Shape {
        rows: 4,
        cols: 4,
        bytes_per_sample: 2,
    };

    #[test]
    fn packbits_lengths() {
        assert_eq!(packbits_len(&[0x02, 1, 2, 3], 100), 3);
        assert_eq!(packbits_len(&[0xFE, 7], 100), 3);
        assert_eq!(packbits_len(&[0x80, 0x00, 9], 100), 1);
        // A literal run cut short counts only what is there.
        assert_eq!(packbits_len(&[0x05, 1, 2], 100), 2);
        assert_eq!(packbits_len(&[0xFE], 100), 0);
    }

    #[test]
    fn random_rle_headers_are_refused() {
        let mut f = vec![0xABu8; 80];
        assert!(check_rle(&f, SHAPE).unwrap_err().contains("segments"));
        f[..4].copy_from_slice(&2u32.to_le_bytes());
        f[4..8].copy_from_slice(&64u32.to_le_bytes());
        f[8..12].copy_from_slice(&1000u32.to_le_bytes());
        assert!(check_rle(&f, SHAPE).unwrap_err().contains("offsets"));
        assert!(check_rle(&[0, 1], SHAPE).unwrap_err().contains("shorter"));
    }

    #[test]
    fn j2k_tile_counts_are_bounded() {
        // SOC, SIZ: 4×4 image at offset 2^32 − 5, tiles of 1×1 from the origin.
        let mut v = vec![0xFF, 0x4F, 0xFF, 0x51, 0, 41, 0, 0];
        let far = u32::MAX - 4;
        for x in [far + 4, far + 4, far, far, 1, 1, 0, 0] {
            v.extend(x.to_be_bytes());
        }
        v.extend([0, 1, 15, 1, 1]);
        let e = check_j2k(&v, SHAPE).unwrap_err();
        assert!(e.contains("tiles of 1x1"), "{e}");
    }

    #[test]
    fn jpeg_headers() {
        let sof = |marker: u8, p: u8, y: u16, x: u16| {
            let mut v = vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 4, 0, 0, 0xFF, marker, 0, 11, p];
            v.extend(y.to_be_bytes());
            v.extend(x.to_be_bytes());
            v.extend([1, 1, 0x11, 0]);
            v
        };
        assert!(check_jpeg(&sof(0xC1, 12, 4, 4), SHAPE)
            .unwrap_err()
            .contains("12-bit"));
        assert!(check_jpeg(&sof(0xC3, 12, 4, 4), SHAPE).is_ok());
        assert!(check_jpeg(&sof(0xC3, 12, 60000, 60000), SHAPE)
            .unwrap_err()
            .contains("60000x60000"));
        assert!(check_jpeg(&[0xFF, 0xD8, 0xFF], SHAPE).is_err());
    }
}
