//! The input half of the structured fuzzing: every input format written here from a random
//! volume, mutated (bytes, text header lines, NIfTI header fields) and read to the end.

use std::fs;
use std::io::Write;
use std::path::Path;

use brickcast_store::input::{self, ByteOrder, RawOptions};
use brickcast_store::{VolumeMeta, VolumeSource, VoxelType};
use brickcast_testkit::Rng;
use flate2::write::{GzEncoder, ZlibEncoder};
use flate2::Compression;

use super::{check_message, mutate_bytes, Vol};

// ---------------------------------------------------------------- inputs

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Raw,
    NrrdRaw,
    NrrdGzip,
    NhdrRaw,
    NhdrGzip,
    Nii,
    NiiGz,
    MhaRaw,
    MhaZlib,
    MhaGzip,
    MhdRaw,
    MhdZlib,
}

const FORMATS: [Format; 12] = [
    Format::Raw,
    Format::NrrdRaw,
    Format::NrrdGzip,
    Format::NhdrRaw,
    Format::NhdrGzip,
    Format::Nii,
    Format::NiiGz,
    Format::MhaRaw,
    Format::MhaZlib,
    Format::MhaGzip,
    Format::MhdRaw,
    Format::MhdZlib,
];

/// The files of one input: the file to open, an optional detached data file, and where the
/// voxel data starts in the file that holds it.
struct Files {
    main: Vec<u8>,
    data: Option<Vec<u8>>,
    /// Offset of the voxel data (compressed or not) in the file holding it.
    data_start: usize,
    /// The voxel data is one checksummed stream (gzip or zlib).
    compressed: bool,
    /// The whole main file is one checksummed stream (`.nii.gz`).
    all_compressed: bool,
}

fn gzip(b: &[u8], rng: &mut Rng) -> Vec<u8> {
    let level = *rng.pick(&[0u32, 1, 6, 9]);
    if rng.chance(20) && b.len() > 4 {
        // Two members.
        let cut = rng.range(1, b.len() as u64 - 1) as usize;
        let mut out = Vec::new();
        for part in [&b[..cut], &b[cut..]] {
            let mut e = GzEncoder::new(Vec::new(), Compression::new(level));
            e.write_all(part).unwrap();
            out.extend(e.finish().unwrap());
        }
        return out;
    }
    let mut e = GzEncoder::new(Vec::new(), Compression::new(level));
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn zlib(b: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut e = ZlibEncoder::new(Vec::new(), Compression::new(*rng.pick(&[0u32, 1, 6, 9])));
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn type_name(f: Format, ty: VoxelType) -> &'static str {
    let nrrd = matches!(
        f,
        Format::NrrdRaw | Format::NrrdGzip | Format::NhdrRaw | Format::NhdrGzip
    );
    match (nrrd, ty) {
        (true, VoxelType::U8) => "uchar",
        (true, VoxelType::U16) => "ushort",
        (true, VoxelType::I16) => "short",
        (true, VoxelType::F32) => "float",
        (false, VoxelType::U8) => "MET_UCHAR",
        (false, VoxelType::U16) => "MET_USHORT",
        (false, VoxelType::I16) => "MET_SHORT",
        (false, VoxelType::F32) => "MET_FLOAT",
    }
}

/// A NIfTI-1 header (348 bytes, 4 extension bytes) for `vol`.
fn nii_header(vol: &Vol, order: ByteOrder) -> Vec<u8> {
    let big = order == ByteOrder::Big;
    let mut b = vec![0u8; 352];
    let put16 = |b: &mut Vec<u8>, o: usize, v: i16| {
        b[o..o + 2].copy_from_slice(&if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let put32 = |b: &mut Vec<u8>, o: usize, v: [u8; 4]| {
        let mut v = v;
        if big {
            v.reverse();
        }
        b[o..o + 4].copy_from_slice(&v);
    };
    put32(&mut b, 0, 348i32.to_le_bytes());
    let dims = [
        3i16,
        vol.dims[0] as i16,
        vol.dims[1] as i16,
        vol.dims[2] as i16,
        1,
        1,
        1,
        1,
    ];
    for (i, d) in dims.iter().enumerate() {
        put16(&mut b, 40 + 2 * i, *d);
    }
    let (code, bits) = match vol.ty {
        VoxelType::U8 => (2, 8),
        VoxelType::U16 => (512, 16),
        VoxelType::I16 => (4, 16),
        VoxelType::F32 => (16, 32),
    };
    put16(&mut b, 70, code);
    put16(&mut b, 72, bits);
    for (i, p) in [1.0f32, 1.0, 0.5, 2.0, 1.0, 1.0, 1.0, 1.0]
        .iter()
        .enumerate()
    {
        put32(&mut b, 76 + 4 * i, p.to_le_bytes());
    }
    put32(&mut b, 108, 352f32.to_le_bytes());
    put32(&mut b, 112, 1f32.to_le_bytes());
    put16(&mut b, 252, 1);
    b[344..348].copy_from_slice(b"n+1\0");
    b
}

/// Field-aware edit of a NIfTI header: one field set to an interesting value.
fn edit_nii(rng: &mut Rng, h: &mut [u8], order: ByteOrder) -> String {
    let big = order == ByteOrder::Big;
    let i16_fields: [(&str, usize); 11] = [
        ("dim[0]", 40),
        ("dim[1]", 42),
        ("dim[2]", 44),
        ("dim[3]", 46),
        ("dim[4]", 48),
        ("datatype", 70),
        ("bitpix", 72),
        ("qform_code", 252),
        ("sform_code", 254),
        ("dim[7]", 54),
        ("dim[5]", 50),
    ];
    let f32_fields: [(&str, usize); 7] = [
        ("pixdim[1]", 80),
        ("pixdim[3]", 88),
        ("vox_offset", 108),
        ("scl_slope", 112),
        ("scl_inter", 116),
        ("qoffset_x", 268),
        ("srow_x[3]", 292),
    ];
    match rng.below(10) {
        0..=5 => {
            let (name, o) = *rng.pick(&i16_fields);
            let v = *rng.pick(&[
                0i16,
                1,
                2,
                3,
                4,
                5,
                7,
                8,
                9,
                -1,
                -4,
                16,
                32,
                64,
                128,
                256,
                512,
                768,
                300,
                i16::MAX,
                i16::MIN,
            ]);
            h[o..o + 2].copy_from_slice(&if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
            format!("{name} = {v}")
        }
        6..=8 => {
            let (name, o) = *rng.pick(&f32_fields);
            let v = *rng.pick(&[
                0f32,
                -0.0,
                1.0,
                2.0,
                -1.0,
                0.5,
                348.0,
                351.0,
                356.0,
                352.5,
                1e30,
                3e38,
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::MIN_POSITIVE,
            ]);
            let b = if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            h[o..o + 4].copy_from_slice(&b);
            format!("{name} = {v}")
        }
        _ => {
            let (what, o, v): (&str, usize, &[u8]) = *rng.pick(&[
                ("magic", 344usize, &b"ni1\0"[..]),
                ("magic", 344, b"n+2\0"),
                ("sizeof_hdr", 0, &[0x1c, 0x02, 0, 0]),
                ("sizeof_hdr", 0, &[0, 0, 1, 0x5c]),
            ]);
            h[o..o + v.len()].copy_from_slice(v);
            format!("{what} = {v:?}")
        }
    }
}

fn nrrd_header(f: Format, vol: &Vol, order: ByteOrder, rng: &mut Rng) -> String {
    let enc = if matches!(f, Format::NrrdGzip | Format::NhdrGzip) {
        "gzip"
    } else {
        "raw"
    };
    let endian = if order == ByteOrder::Big {
        "big"
    } else {
        "little"
    };
    let geometry = if rng.chance(50) {
        "spacings: 1 0.5 2\n".to_string()
    } else {
        "space dimension: 3\nspace directions: (1,0,0) (0,-0.5,0) (0,0,2)\nspace origin: (1,2,3)\n"
            .to_string()
    };
    format!(
        "NRRD0004\n# fuzz\ntype: {}\ndimension: 3\nsizes: {} {} {}\nendian: {endian}\nencoding: {enc}\n{geometry}",
        type_name(f, vol.ty),
        vol.dims[0],
        vol.dims[1],
        vol.dims[2]
    )
}

fn mhd_header(f: Format, vol: &Vol, order: ByteOrder) -> String {
    let compressed = matches!(f, Format::MhaZlib | Format::MhaGzip | Format::MhdZlib);
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = {}\nCompressedData = {}\nTransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = 0 0 0\nElementSpacing = 1 0.5 2\nDimSize = {} {} {}\nElementType = {}\n",
        if order == ByteOrder::Big { "True" } else { "False" },
        if compressed { "True" } else { "False" },
        vol.dims[0],
        vol.dims[1],
        vol.dims[2],
        type_name(f, vol.ty)
    )
}

/// Interesting replacement values for a text header line's value.
const TOKENS: &[&str] = &[
    "0",
    "1",
    "2",
    "3",
    "4",
    "-1",
    "-2",
    "65536",
    "1048577",
    "4294967296",
    "18446744073709551616",
    "1e300",
    "-1e300",
    "1e-300",
    "nan",
    "inf",
    "",
    " ",
    "x",
    "raw",
    "gzip",
    "gz",
    "bzip2",
    "big",
    "little",
    "none",
    "LOCAL",
    "True",
    "False",
    "ushort",
    "short",
    "float",
    "uchar",
    "double",
    "MET_SHORT",
    "MET_FLOAT",
    "MET_DOUBLE",
    "(1,0,0) (0,1,0) (0,0,1)",
    "(0.7,0.7,0) (0,1,0) (0,0,1)",
    "none (1,0,0) (0,1,0) (0,0,1)",
    "1 1 1",
    "2 2 2",
    "1 2",
    "1 2 3 4",
    "data.raw",
    "/",
    ".",
    "LIST",
    "%d 1 2 1",
];

/// Keys worth inserting into a text header.
const KEYS: &[&str] = &[
    "byte skip: 3",
    "byte skip: -1",
    "line skip: 1",
    "data file: nowhere.raw",
    "dimension: 4",
    "kinds: domain domain domain",
    "HeaderSize = 4",
    "HeaderSize = -1",
    "ElementNumberOfChannels = 2",
    "CompressedData = True",
    "CompressedDataSize = 12",
    "ElementDataFile = LOCAL",
    "NDims = 4",
];

/// A text-aware edit of the header text `t` (lines ending in `\n`, up to `end`).
fn edit_text(rng: &mut Rng, t: &mut Vec<u8>, end: usize) -> String {
    let text = String::from_utf8_lossy(&t[..end]).into_owned();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return "empty header".into();
    }
    // Keep the magic and the blank line of attached NRRD in place most of the time.
    let i = rng.range(0, lines.len() as u64 - 1) as usize;
    let what = match rng.below(8) {
        0..=3 => {
            let line = &lines[i];
            let sep = line.find(['=', ':']).map_or(line.len(), |s| s + 1);
            let tok = *rng.pick(TOKENS);
            let new = format!("{} {tok}", &line[..sep]);
            let w = format!("line {i} `{line}` -> `{new}`");
            lines[i] = new;
            w
        }
        4 => {
            let w = format!("deleted line {i} `{}`", lines[i]);
            lines.remove(i);
            w
        }
        5 => {
            let w = format!("duplicated line {i} `{}`", lines[i]);
            let l = lines[i].clone();
            lines.insert(i, l);
            w
        }
        6 => {
            let j = rng.range(0, lines.len() as u64 - 1) as usize;
            lines.swap(i, j);
            format!("swapped lines {i} and {j}")
        }
        _ => {
            let k = rng.pick(KEYS).to_string();
            let w = format!("inserted `{k}` at line {i}");
            lines.insert(i, k);
            w
        }
    };
    let mut new = lines.join("\n");
    new.push('\n');
    if text.ends_with("\n\n") {
        new.push('\n');
    }
    t.splice(..end, new.into_bytes());
    what
}

fn build_input(rng: &mut Rng, f: Format, vol: &Vol, order: ByteOrder) -> Files {
    let data = vol.bytes(order);
    let plain = |main: Vec<u8>, start: usize| Files {
        main,
        data: None,
        data_start: start,
        compressed: false,
        all_compressed: false,
    };
    match f {
        Format::Raw => plain(data, 0),
        Format::NrrdRaw | Format::NrrdGzip => {
            let head = nrrd_header(f, vol, order, rng) + "\n";
            let body = if f == Format::NrrdGzip {
                gzip(&data, rng)
            } else {
                data
            };
            Files {
                main: [head.as_bytes(), &body].concat(),
                data: None,
                data_start: head.len(),
                compressed: f == Format::NrrdGzip,
                all_compressed: false,
            }
        }
        Format::NhdrRaw | Format::NhdrGzip => {
            let head = nrrd_header(f, vol, order, rng) + "data file: fuzz-data.bin\n";
            let gz = f == Format::NhdrGzip;
            Files {
                main: head.into_bytes(),
                data: Some(if gz { gzip(&data, rng) } else { data }),
                data_start: 0,
                compressed: gz,
                all_compressed: false,
            }
        }
        Format::Nii | Format::NiiGz => {
            let file = [nii_header(vol, order), data].concat();
            if f == Format::NiiGz {
                Files {
                    main: gzip(&file, rng),
                    data: None,
                    data_start: 0,
                    compressed: true,
                    all_compressed: true,
                }
            } else {
                plain(file, 352)
            }
        }
        Format::MhaRaw | Format::MhaZlib | Format::MhaGzip => {
            let head = mhd_header(f, vol, order) + "ElementDataFile = LOCAL\n";
            let body = match f {
                Format::MhaZlib => zlib(&data, rng),
                Format::MhaGzip => gzip(&data, rng),
                _ => data,
            };
            Files {
                main: [head.as_bytes(), &body].concat(),
                data: None,
                data_start: head.len(),
                compressed: f != Format::MhaRaw,
                all_compressed: false,
            }
        }
        Format::MhdRaw | Format::MhdZlib => {
            let head = mhd_header(f, vol, order) + "ElementDataFile = fuzz-data.bin\n";
            let z = f == Format::MhdZlib;
            Files {
                main: head.into_bytes(),
                data: Some(if z { zlib(&data, rng) } else { data }),
                data_start: 0,
                compressed: z,
                all_compressed: false,
            }
        }
    }
}

fn file_name(f: Format) -> &'static str {
    match f {
        Format::Raw => "fuzz.raw",
        Format::NrrdRaw | Format::NrrdGzip => "fuzz.nrrd",
        Format::NhdrRaw | Format::NhdrGzip => "fuzz.nhdr",
        Format::Nii => "fuzz.nii",
        Format::NiiGz => "fuzz.nii.gz",
        Format::MhaRaw | Format::MhaZlib | Format::MhaGzip => "fuzz.mha",
        Format::MhdRaw | Format::MhdZlib => "fuzz.mhd",
    }
}

/// What the mutations may do to an `Ok` result.
#[derive(Debug, PartialEq, Eq)]
enum Expect {
    /// Every mutated byte is covered by a checksum: `Ok` must give the original voxels.
    Exact,
    /// Uncompressed voxel data changed length: it must be refused.
    Error,
    /// Anything but a panic, a hang or an unclean error.
    Any,
}

/// Reads every slice of `path` (skipping absurd claims this harness would have to allocate).
fn read_input(path: &Path, raw: &RawOptions) -> Result<Option<(VolumeMeta, Vec<u8>)>, String> {
    let mut src = input::open(path, raw).map_err(|e| e.to_string())?;
    let m = src.meta().clone();
    let total = m.slice_bytes() as u64 * m.dims[2];
    if m.slice_bytes() > 64 << 20 || total > 1 << 30 {
        return Ok(None);
    }
    let mut out = vec![0u8; total as usize];
    for s in out.chunks_exact_mut(m.slice_bytes()) {
        src.read_slice(s).map_err(|e| e.to_string())?;
    }
    Ok(Some((m, out)))
}

pub fn input_case(seed: u64, dir: &Path) -> Result<String, String> {
    let mut rng = Rng::new(seed);
    let vol = Vol::random(&mut rng);
    let f = *rng.pick(&FORMATS);
    let order = if vol.ty.size() > 1 && rng.chance(40) {
        ByteOrder::Big
    } else {
        ByteOrder::Little
    };
    let mut files = build_input(&mut rng, f, &vol, order);
    let mut expect = Expect::Exact;
    let mut what = Vec::new();
    for _ in 0..rng.range(1, 2) {
        let detached = files.data.is_some();
        // Which file and which part of it.
        let in_data = rng.chance(55);
        let header_len = if detached {
            files.main.len()
        } else {
            files.data_start
        };
        let (e, w) = if detached && in_data {
            let d = files.data.as_mut().expect("data file");
            let len = d.len();
            let (at, resized) = mutate_bytes(&mut rng, d, 0..len);
            let e = match (files.compressed, resized) {
                (true, _) => Expect::Exact,
                (false, true) => Expect::Error,
                (false, false) => Expect::Any,
            };
            (e, format!("data file at {at} (resized {resized})"))
        } else if files.all_compressed {
            // Edit a header field, then compress again: a valid stream that says something
            // else (only while the stream is still the one built here).
            let plain = {
                use std::io::Read;
                let mut d = flate2::read::MultiGzDecoder::new(&files.main[..]);
                let mut v = Vec::new();
                d.read_to_end(&mut v)
                    .ok()
                    .filter(|_| v.len() >= 348)
                    .map(|_| v)
            };
            if let (Some(mut plain), true) = (plain, rng.chance(30)) {
                let w = edit_nii(&mut rng, &mut plain[..348], order);
                files.main = gzip(&plain, &mut rng);
                (Expect::Any, format!("nii field {w}"))
            } else {
                let len = files.main.len();
                let (at, resized) = mutate_bytes(&mut rng, &mut files.main, 0..len);
                (
                    Expect::Exact,
                    format!("compressed file at {at} (resized {resized})"),
                )
            }
        } else if in_data && f != Format::Raw && header_len < files.main.len() {
            let len = files.main.len();
            let (at, resized) = mutate_bytes(&mut rng, &mut files.main, header_len..len);
            let e = match (files.compressed, resized) {
                (true, _) => Expect::Exact,
                (false, true) => Expect::Error,
                (false, false) => Expect::Any,
            };
            (e, format!("data at {at} (resized {resized})"))
        } else if f == Format::Raw {
            let len = files.main.len();
            let (at, resized) = mutate_bytes(&mut rng, &mut files.main, 0..len);
            let e = if resized { Expect::Error } else { Expect::Any };
            (e, format!("raw at {at} (resized {resized})"))
        } else if matches!(f, Format::Nii) {
            if rng.chance(60) {
                let w = edit_nii(&mut rng, &mut files.main[..348], order);
                (Expect::Any, format!("nii field {w}"))
            } else {
                let (at, r) = mutate_bytes(&mut rng, &mut files.main, 0..352);
                (Expect::Any, format!("nii header at {at} (resized {r})"))
            }
        } else if rng.chance(60) {
            let w = edit_text(&mut rng, &mut files.main, header_len);
            (Expect::Any, format!("text: {w}"))
        } else {
            let (at, r) = mutate_bytes(&mut rng, &mut files.main, 0..header_len);
            (Expect::Any, format!("header bytes at {at} (resized {r})"))
        };
        // The weakest expectation of all mutations holds.
        expect = match (expect, e) {
            (Expect::Any, _) | (_, Expect::Any) => Expect::Any,
            (Expect::Error, _) | (_, Expect::Error) => Expect::Error,
            _ => Expect::Exact,
        };
        what.push(w);
        // Only the first mutation's position bookkeeping is reliable.
        if !matches!(expect, Expect::Exact) {
            break;
        }
    }
    let main = dir.join(file_name(f));
    let data = dir.join("fuzz-data.bin");
    fs::write(&main, &files.main).unwrap();
    match &files.data {
        Some(d) => fs::write(&data, d).unwrap(),
        None => {
            let _ = fs::remove_file(&data);
        }
    }
    let raw = RawOptions {
        dims: Some(vol.dims),
        voxel_type: Some(vol.ty),
        spacing: None,
        byte_order: order,
    };
    let label = format!("{f:?} {order:?} {:?} {}: {what:?}", vol.dims, vol.ty);
    let r = read_input(&main, &raw);
    match (r, &expect) {
        (Err(msg), _) => {
            check_message(&msg, &[&main, &data]).map_err(|e| format!("{label}: {e}"))?;
            Ok(format!("{label} -> refused"))
        }
        (Ok(None), _) => Ok(format!("{label} -> absurd claim, not read")),
        (Ok(Some(_)), Expect::Error) => Err(format!(
            "{label}: uncompressed data of another length read without error"
        )),
        (Ok(Some((m, got))), Expect::Exact) => {
            if m.dims != vol.dims || m.voxel_type != vol.ty || got != vol.le {
                return Err(format!(
                    "{label}: read Ok with other voxels ({:?} {}) though a checksum covers every change",
                    m.dims, m.voxel_type
                ));
            }
            Ok(format!("{label} -> read exactly"))
        }
        (Ok(Some(_)), Expect::Any) => Ok(format!("{label} -> read")),
    }
}
