//! DICOM transfer syntaxes beyond the uncompressed ones: JPEG 2000 lossless and lossy decoded
//! (code streams written by OpenJPEG through Pillow, kept here as bytes), JPEG-LS and 12-bit
//! JPEG refused by name with a reason, RLE frames of every bit depth decoded, and compressed
//! frames whose headers disagree with the image refused before a decoder sees them.

mod dicom_common;

use brickcast_formats::VolumeSource;
use brickcast_store::VoxelType;
use dicom_common::{f32s, i16s, one_line_error, open_default, read_all, rle16, u16s, Ds};
use dicom_dictionary_std::uids;

/// 8×6 pixels, value `(i · 83) mod 4096` at index i, 16-bit precision, reversible wavelet.
const J2K_LOSSLESS: &str = "ff4fff5100290000000000080000000600000000000000000000000800000006000000000000000000010f0101ff52000c00000001000204040001ff5c000a4080888890888890ff640025000143726561746564206279204f70656e4a5045472076657273696f6e20322e352e34ff90000a00000000003d0001ff93dff890500781575a39a0ea7f3973c00fc00e003ed0300d009908fd53c007da0900fd81c01bf5babd0cbf281cf8413fffd9";
/// The same pixels, irreversible wavelet at rate 8.
const J2K_LOSSY: &str = "ff4fff5100290000000000080000000600000000000000000000000800000006000000000000000000010f0101ff52000c00000001000204040000ff5c0011429f5290059005904797d397d39762ff640025000143726561746564206279204f70656e4a5045472076657273696f6e20322e352e34ff90000a00000000002c0001ff93cfe0200647dc0b22798961c008a00382000d010851a00f88280cbf486931ffd9";
/// What OpenJPEG (through Pillow) decodes `J2K_LOSSY` to.
const J2K_LOSSY_DECODED: [u16; 48] = [
    6, 61, 148, 211, 283, 400, 500, 525, 699, 754, 842, 904, 976, 1093, 1193, 1218, 1347, 1402,
    1489, 1552, 1624, 1741, 1841, 1866, 2040, 2094, 2182, 2245, 2316, 2433, 2533, 2559, 2682, 2736,
    2824, 2886, 2958, 3075, 3175, 3201, 3345, 3399, 3487, 3549, 3621, 3738, 3838, 3864,
];

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn pattern() -> Vec<u16> {
    (0..48u16).map(|i| (i as u32 * 83 % 4096) as u16).collect()
}

/// Writes one image in a directory of its own (kept alive by the returned guard).
fn j2k_image(
    guard: &mut Vec<tempfile::TempDir>,
    name: &str,
    stream: Vec<u8>,
    ts: &str,
) -> std::path::PathBuf {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    guard.push(dir);
    Ds::image("1.3.1", 6, 8, 16, 16, false)
        .axial([0.0, 0.0, 0.0], [0.5, 0.5])
        .fragments(vec![stream])
        .write(&p, ts);
    p
}

#[test]
fn jpeg2000_lossless_and_lossy_decode() {
    let mut g = Vec::new();
    let p = j2k_image(&mut g, "a.dcm", hex(J2K_LOSSLESS), uids::JPEG2000_LOSSLESS);
    let mut src = open_default(&p).unwrap();
    assert_eq!(src.meta().dims, [8, 6, 1]);
    // 16 bits stored, unsigned: u16.
    assert_eq!(src.meta().voxel_type, VoxelType::U16);
    assert_eq!(u16s(&read_all(&mut src).unwrap()), pattern());

    let p = j2k_image(&mut g, "b.dcm", hex(J2K_LOSSY), uids::JPEG2000);
    let mut src = open_default(&p).unwrap();
    let got = u16s(&read_all(&mut src).unwrap());
    assert_eq!(
        got,
        J2K_LOSSY_DECODED.to_vec(),
        "openjp2 decodes the lossy stream as OpenJPEG does"
    );
}

#[test]
fn jpeg2000_headers_that_disagree_with_the_image_are_refused() {
    let mut g = Vec::new();
    // SIZ says 8×6; the image says 7 rows.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rows.dcm");
    Ds::image("1.3.2", 7, 8, 16, 16, false)
        .axial([0.0; 3], [1.0, 1.0])
        .fragments(vec![hex(J2K_LOSSLESS)])
        .write(&p, uids::JPEG2000_LOSSLESS);
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "JPEG 2000 image header gives 8x6 pixels");
    // A huge size in SIZ: refused before the decoder allocates for it.
    let mut big = hex(J2K_LOSSLESS);
    big[8..12].copy_from_slice(&60000u32.to_be_bytes());
    big[12..16].copy_from_slice(&60000u32.to_be_bytes());
    let p = j2k_image(&mut g, "big.dcm", big, uids::JPEG2000_LOSSLESS);
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "60000x60000");
    // Not a code stream at all.
    let p = j2k_image(&mut g, "junk.dcm", vec![7; 64], uids::JPEG2000_LOSSLESS);
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "does not start with the SOC and SIZ markers");
    // A code stream cut after its header: the decoder's error, on one line.
    let p = j2k_image(
        &mut g,
        "cut.dcm",
        hex(J2K_LOSSLESS)[..90].to_vec(),
        uids::JPEG2000_LOSSLESS,
    );
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "");
}

/// A JPEG stream of only SOI and a frame header (SOF marker `marker`).
fn jpeg_header(marker: u8, precision: u8, rows: u16, cols: u16) -> Vec<u8> {
    let mut v = vec![0xFF, 0xD8, 0xFF, marker, 0, 11, precision];
    v.extend(rows.to_be_bytes());
    v.extend(cols.to_be_bytes());
    v.extend([1, 1, 0x11, 0, 0xFF, 0xD9]);
    v
}

#[test]
fn jpeg_frame_headers_are_checked_before_decoding() {
    let mut g = Vec::new();
    let mut write = |name: &str, frag: Vec<u8>, ts: &str, bits: u16, stored: u16| {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        g.push(dir);
        Ds::image("1.3.3", 4, 4, bits, stored, false)
            .axial([0.0; 3], [1.0, 1.0])
            .fragments(vec![frag])
            .write(&p, ts);
        p
    };
    // A baseline frame header claiming 60000×60000 pixels: no decoder sees it.
    let p = write(
        "huge.dcm",
        jpeg_header(0xC0, 8, 60000, 60000),
        uids::JPEG_BASELINE8_BIT,
        8,
        8,
    );
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "JPEG frame header gives 60000x60000 pixels");
    // 12-bit DCT under a syntax the header called 8-bit: refused with the reason.
    let p = write(
        "p12.dcm",
        jpeg_header(0xC1, 12, 4, 4),
        uids::JPEG_BASELINE8_BIT,
        8,
        8,
    );
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "12-bit JPEG (DCT, sample precision 12)");
    // 12-bit JPEG extended: refused when the header is read, before any pixel.
    let p = write(
        "ext12.dcm",
        jpeg_header(0xC1, 12, 4, 4),
        uids::JPEG_EXTENDED12_BIT,
        16,
        12,
    );
    one_line_error(
        open_default(&p),
        &p,
        "JPEG Extended (Process 2 & 4) (1.2.840.10008.1.2.4.51): 12-bit JPEG",
    );
    // No SOI.
    let p = write(
        "nosoi.dcm",
        vec![1, 2, 3, 4],
        uids::JPEG_BASELINE8_BIT,
        8,
        8,
    );
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "does not start with an SOI marker");
}

#[test]
fn jpeg_ls_is_refused_by_name_with_a_reason() {
    let dir = tempfile::tempdir().unwrap();
    for ts in [uids::JPEGLS_LOSSLESS, "1.2.840.10008.1.2.4.81"] {
        let p = dir.path().join("ls.dcm");
        Ds::image("1.3.4", 4, 4, 16, 12, false)
            .axial([0.0; 3], [1.0, 1.0])
            .fragments(vec![vec![0xFF, 0xD8, 0xFF, 0xF7]])
            .write(&p, ts);
        let m = one_line_error(open_default(&p), &p, "brickcast has no JPEG-LS decoder");
        assert!(m.contains(ts) && m.contains("CharLS"), "{m}");
    }
}

#[test]
fn rle_frames_of_8_16_and_32_bits_decode() {
    let dir = tempfile::tempdir().unwrap();
    // 16 bits, signed: through the shared RLE writer.
    let px: Vec<u16> = (0..12).map(|i| (i as i16 * 300 - 1700) as u16).collect();
    let p = dir.path().join("a16.dcm");
    Ds::image("1.3.5", 3, 4, 16, 16, true)
        .axial([0.0; 3], [1.0, 1.0])
        .fragments(vec![rle16(&px)])
        .write(&p, uids::RLE_LOSSLESS);
    let got = i16s(&read_all(&mut open_default(&p).unwrap()).unwrap());
    assert_eq!(got, px.iter().map(|&v| v as i16).collect::<Vec<_>>());
    // 32 bits (RT dose): four segments, most significant byte first; replicate runs too.
    let vals: Vec<u32> = (0..12).map(|i| i * 70_001).collect();
    let mut segs: Vec<Vec<u8>> = (0..4)
        .map(|s| {
            let b: Vec<u8> = vals.iter().map(|&v| (v >> (24 - 8 * s)) as u8).collect();
            let mut out = vec![(b.len() - 1) as u8];
            out.extend(b);
            out
        })
        .collect();
    // Segment 1 (the top byte) is all zeros: one replicate run of 12.
    segs[0] = vec![(1i8 - 12) as u8, 0];
    let mut frag = vec![0u8; 64];
    frag[..4].copy_from_slice(&4u32.to_le_bytes());
    let mut off = 64u32;
    for (i, s) in segs.iter().enumerate() {
        frag[4 + 4 * i..8 + 4 * i].copy_from_slice(&off.to_le_bytes());
        off += s.len() as u32;
    }
    segs.iter().for_each(|s| frag.extend(s));
    let p = dir.path().join("a32.dcm");
    Ds::image("1.3.6", 3, 4, 32, 32, false)
        .axial([0.0; 3], [1.0, 1.0])
        .fragments(vec![frag])
        .write(&p, uids::RLE_LOSSLESS);
    let mut src = open_default(&p).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::F32);
    let got = f32s(&read_all(&mut src).unwrap());
    assert_eq!(got, vals.iter().map(|&v| v as f32).collect::<Vec<_>>());
    // 8 bits: one segment.
    let px8: Vec<u8> = (0..12).map(|i| i * 20).collect();
    let mut frag = vec![0u8; 64];
    frag[..4].copy_from_slice(&1u32.to_le_bytes());
    frag[4..8].copy_from_slice(&64u32.to_le_bytes());
    frag.push(11);
    frag.extend(&px8);
    frag.push(0x80);
    let p = dir.path().join("a8.dcm");
    Ds::image("1.3.7", 3, 4, 8, 8, false)
        .axial([0.0; 3], [1.0, 1.0])
        .fragments(vec![frag])
        .write(&p, uids::RLE_LOSSLESS);
    let got = i16s(&read_all(&mut open_default(&p).unwrap()).unwrap());
    assert_eq!(got, px8.iter().map(|&v| v as i16).collect::<Vec<_>>());
}
