//! Input formats through `input::open`: small volumes written in every supported variant of
//! NRRD, MetaImage and NIfTI-1 must stream back as the expected little-endian voxels with the
//! right meta; malformed headers must give an error naming the file; and, where the shared
//! data set is present, the converted reference files must equal their raw originals.

use std::fs;
use std::io::Write;
use std::path::Path;

use brickcast_store::input::{self, ByteOrder, RawOptions};
use brickcast_store::{InputError, VolumeSource, VoxelType};
use brickcast_testkit::{shared_files_or_skip, RawVolume, VOXEL_TYPES};
use flate2::write::{GzEncoder, ZlibEncoder};
use flate2::Compression as Level;

const ORDERS: [ByteOrder; 2] = [ByteOrder::Little, ByteOrder::Big];

/// A test volume of hashed voxel values (a different one for each `seed`).
fn vol(ty: VoxelType, dims: [u64; 3], spacing: [f64; 3], seed: u32) -> RawVolume {
    let mut i = 0u32;
    RawVolume::from_f64(dims, ty, |_| {
        let r = i
            .wrapping_mul(2_654_435_761)
            .wrapping_add(seed.wrapping_mul(40_503))
            ^ (i << 7);
        i += 1;
        match ty {
            VoxelType::U8 => r as u8 as f64,
            VoxelType::U16 => r as u16 as f64,
            VoxelType::I16 => r as u16 as i16 as f64,
            VoxelType::F32 => ((r % 20001) as f32 * 0.37 - 3700.0) as f64,
        }
    })
    .with_spacing(spacing)
}

/// The dimensions as a header writes them: `nx ny nz`.
fn dims_str(v: &RawVolume) -> String {
    let [nx, ny, nz] = v.dims();
    format!("{nx} {ny} {nz}")
}

fn gzip(b: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Level::default());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn zlib(b: &[u8]) -> Vec<u8> {
    let mut e = ZlibEncoder::new(Vec::new(), Level::default());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn write(path: &Path, parts: &[&[u8]]) {
    fs::write(path, parts.concat()).unwrap();
}

type Source = Box<dyn VolumeSource + Send>;

/// A header edit for a table of cases.
type Edit<T> = Box<dyn Fn(&mut T)>;

/// Opens `path` and reads every slice.
fn read_all(path: &Path) -> Result<(Source, Vec<Vec<u8>>), InputError> {
    let mut src = input::open(path, &RawOptions::default())?;
    let meta = src.meta().clone();
    let mut slices = Vec::new();
    for _ in 0..meta.dims[2] {
        let mut buf = vec![0u8; meta.slice_bytes()];
        src.read_slice(&mut buf)?;
        slices.push(buf);
    }
    Ok((src, slices))
}

/// Reads `path` and checks meta and every slice against `v`.
fn expect_volume(what: &str, path: &Path, v: &RawVolume) {
    let (src, slices) = read_all(path).unwrap_or_else(|e| panic!("{what}: {e}"));
    let m = src.meta();
    assert_eq!(m.dims, v.meta.dims, "{what}: dims");
    assert_eq!(m.voxel_type, v.voxel_type(), "{what}: voxel type");
    for a in 0..3 {
        assert!(
            (m.spacing[a] - v.meta.spacing[a]).abs() < 1e-9 * v.meta.spacing[a],
            "{what}: spacing {:?}, expected {:?}",
            m.spacing,
            v.meta.spacing
        );
    }
    let sb = m.slice_bytes();
    for (z, s) in slices.iter().enumerate() {
        let want = &v.bytes[z * sb..(z + 1) * sb];
        if s != want {
            let i = s.iter().zip(want).position(|(a, b)| a != b).unwrap();
            panic!(
                "{what}: slice {z} differs from byte {i} (voxel {}): got {:02x?}, expected {:02x?}",
                i / v.voxel_type().size(),
                &s[i..(i + 8).min(sb)],
                &want[i..(i + 8).min(sb)]
            );
        }
    }
}

/// Expects an error whose message contains the file name of `names` and every `parts`.
fn expect_error(what: &str, path: &Path, names: &Path, parts: &[&str]) -> InputError {
    let e = match read_all(path) {
        Ok(_) => panic!("{what}: opened and read without error"),
        Err(e) => e,
    };
    let msg = e.to_string();
    let name = names.file_name().unwrap().to_string_lossy();
    assert!(
        msg.contains(&*name),
        "{what}: `{msg}` does not name `{name}`"
    );
    for p in parts {
        assert!(
            msg.to_lowercase().contains(&p.to_lowercase()),
            "{what}: `{msg}` does not mention `{p}`"
        );
    }
    e
}

// ---------------------------------------------------------------- NRRD

fn nrrd_type(ty: VoxelType, alias: bool) -> &'static str {
    match (ty, alias) {
        (VoxelType::U8, false) => "uchar",
        (VoxelType::U8, true) => "unsigned char",
        (VoxelType::U16, false) => "ushort",
        (VoxelType::U16, true) => "uint16_t",
        (VoxelType::I16, false) => "short",
        (VoxelType::I16, true) => "signed short int",
        (VoxelType::F32, _) => "float",
    }
}

fn endian(order: ByteOrder) -> &'static str {
    match order {
        ByteOrder::Little => "little",
        ByteOrder::Big => "big",
    }
}

#[test]
fn nrrd_attached_and_detached() {
    let dir = tempfile::tempdir().unwrap();
    let mut n = 0;
    for (ti, ty) in VOXEL_TYPES.into_iter().enumerate() {
        for order in ORDERS {
            for gz in [false, true] {
                n += 1;
                let v = vol(ty, [5, 3, 4], [0.5, 1.0, 2.5], n);
                let enc = if gz { "gzip" } else { "raw" };
                let data = if gz {
                    gzip(&v.bytes_in(order))
                } else {
                    v.bytes_in(order)
                };
                let head = format!(
                    "NRRD0004\n# a comment\ntype: {}\ndimension: 3\nsizes: {}\nendian: {}\nencoding: {enc}\nspacings: 0.5 1 2.5\nspace origin: (1,2,3)\nmy key:=some: value\n",
                    nrrd_type(ty, ti % 2 == 1 && order == ByteOrder::Big),
                    dims_str(&v),
                    endian(order)
                );
                // Attached.
                let p = dir.path().join(format!("a{n}.nrrd"));
                write(&p, &[head.as_bytes(), b"\n", &data]);
                expect_volume(&format!("attached {ty} {order:?} {enc}"), &p, &v);
                // Detached, data file relative to the header's directory.
                let sub = dir.path().join(format!("d{n}"));
                fs::create_dir(&sub).unwrap();
                fs::write(sub.join("vox.bin"), &data).unwrap();
                let p = dir.path().join(format!("d{n}.nhdr"));
                write(
                    &p,
                    &[
                        head.as_bytes(),
                        format!("data file: d{n}/vox.bin\n").as_bytes(),
                    ],
                );
                expect_volume(&format!("detached {ty} {order:?} {enc}"), &p, &v);
            }
        }
    }
}

#[test]
fn nrrd_variants() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::U16, [4, 5, 3], [1.0, 2.0, 3.0], 7);
    let le = v.bytes_in(ByteOrder::Little);
    let be = v.bytes_in(ByteOrder::Big);
    let base = |extra: &str| {
        format!("NRRD0005\ntype: uint16\ndimension: 3\nsizes: 4 5 3\nendian: little\nencoding: raw\n{extra}")
    };
    // (name, header, attached bytes after the blank line, detached data file)
    type Case<'a> = (&'a str, String, Vec<u8>, Option<Vec<u8>>);
    let cases: Vec<Case> = vec![
        ("space directions", base("space: right-anterior-superior\nspace directions: (0,1,0) (-2,0,0) (0,0,3)\n"), le.clone(), None),
        ("space directions, odd spacing", base("space dimension: 3\nspace directions: (1, 0, 0)  (0,2,0)(0,0,3)\n"), le.clone(), None),
        ("negative spacings", base("spacings: -1 2 -3\n"), le.clone(), None),
        ("byte skip", base("byte skip: 5\n"), [&b"HELLO"[..], &le].concat(), None),
        ("line skip", base("line skip: 2\n"), [&b"first line\nsecond\r\n"[..], &le].concat(), None),
        ("line and byte skip", base("line skip: 1\nbyte skip: 3\n"), [&b"a line\nxyz"[..], &le].concat(), None),
        ("CRLF header", base("spacings: 1 2 3\n").replace('\n', "\r\n"), le.clone(), None),
        (
            "4-D with a leading size-1 axis",
            "NRRD0004\ntype: ushort\ndimension: 4\nsizes: 1 4 5 3\nendian: big\nencoding: raw\nspace directions: none (1,0,0) (0,2,0) (0,0,3)\nkinds: scalar domain domain domain\n".into(),
            be.clone(),
            None,
        ),
        (
            "4-D with a trailing size-1 axis",
            "NRRD0004\ntype: ushort\ndimension: 4\nsizes: 4 5 3 1\nendian: big\nencoding: raw\nspacings: 1 2 3 nan\n".into(),
            be.clone(),
            None,
        ),
        ("gzip with byte skip", base("byte skip: 4\n").replace("encoding: raw", "encoding: gz"), gzip(&[&b"SKIP"[..], &le].concat()), None),
        ("detached byte skip -1", base("spacings: 1 2 3\nbyte skip: -1\n"), vec![], Some([&b"some header junk"[..], &le].concat())),
        ("detached line skip", base("spacings: 1 2 3\nline skip: 1\n"), vec![], Some([&b"junk\n"[..], &le].concat())),
        ("field names in other case", base("Spacings: 1 2 3\n").replace("type:", "TYPE:").replace("encoding: raw", "Encoding: RAW"), le.clone(), None),
    ];
    for (i, (name, head, attached, detached)) in cases.into_iter().enumerate() {
        let spacing_given = head.to_lowercase().contains("spacings") || head.contains("directions");
        let want = v.clone().with_spacing(if spacing_given {
            v.meta.spacing
        } else {
            [1.0; 3]
        });
        let p = match detached {
            None => {
                let p = dir.path().join(format!("v{i}.nrrd"));
                let nl = if head.ends_with("\r\n") { "\r\n" } else { "\n" };
                write(&p, &[head.as_bytes(), nl.as_bytes(), &attached]);
                p
            }
            Some(data) => {
                fs::write(dir.path().join(format!("v{i}.raw")), data).unwrap();
                let p = dir.path().join(format!("v{i}.nhdr"));
                write(
                    &p,
                    &[head.as_bytes(), format!("datafile: v{i}.raw\n").as_bytes()],
                );
                p
            }
        };
        expect_volume(name, &p, &want);
    }
}

#[test]
fn nrrd_absolute_data_file_and_u8_without_endian() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::U8, [6, 2, 2], [1.0; 3], 3);
    let data = dir.path().join("abs.raw");
    fs::write(&data, &v.bytes).unwrap();
    let p = dir.path().join("sub").join("abs.nhdr");
    fs::create_dir(dir.path().join("sub")).unwrap();
    fs::write(
        &p,
        format!(
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 6 2 2\nencoding: raw\ndata file: {}\n",
            data.display()
        ),
    )
    .unwrap();
    expect_volume("absolute data file", &p, &v);
}

#[test]
fn nrrd_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let le = vol(VoxelType::U16, [4, 5, 3], [1.0; 3], 1).bytes;
    let good =
        "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 5 3\nendian: little\nencoding: raw\n";
    let cases: Vec<(&str, String, Vec<u8>, &[&str])> = vec![
        (
            "not NRRD",
            good.replace("NRRD0004", "NRRX0004"),
            le.clone(),
            &["not a NRRD"],
        ),
        (
            "no sizes",
            good.replace("sizes: 4 5 3\n", ""),
            le.clone(),
            &["sizes"],
        ),
        (
            "bad size",
            good.replace("4 5 3", "4 five 3"),
            le.clone(),
            &["five"],
        ),
        (
            "too few sizes",
            good.replace("4 5 3", "4 5"),
            le.clone(),
            &["sizes", "expected 3"],
        ),
        (
            "zero size",
            good.replace("4 5 3", "4 0 3"),
            le.clone(),
            &["at least 1"],
        ),
        (
            "dimension 2",
            good.replace("dimension: 3", "dimension: 2")
                .replace("4 5 3", "20 3"),
            le.clone(),
            &["dimension 2"],
        ),
        (
            "4-D",
            good.replace("dimension: 3", "dimension: 4")
                .replace("4 5 3", "2 4 5 3"),
            le.clone(),
            &["4-D"],
        ),
        (
            "no type",
            good.replace("type: ushort\n", ""),
            le.clone(),
            &["type"],
        ),
        (
            "type double",
            good.replace("ushort", "double"),
            le.clone(),
            &["unsupported", "double"],
        ),
        (
            "unknown type",
            good.replace("ushort", "quaternion"),
            le.clone(),
            &["quaternion"],
        ),
        (
            "no endian",
            good.replace("endian: little\n", ""),
            le.clone(),
            &["endian"],
        ),
        (
            "bad endian",
            good.replace("little", "middle"),
            le.clone(),
            &["middle"],
        ),
        (
            "ascii",
            good.replace("encoding: raw", "encoding: ascii"),
            le.clone(),
            &["unsupported", "ascii"],
        ),
        (
            "hex",
            good.replace("encoding: raw", "encoding: hex"),
            le.clone(),
            &["unsupported", "hex"],
        ),
        (
            "bzip2",
            good.replace("encoding: raw", "encoding: bzip2"),
            le.clone(),
            &["unsupported", "bzip2"],
        ),
        (
            "no encoding",
            good.replace("encoding: raw\n", ""),
            le.clone(),
            &["encoding"],
        ),
        (
            "byte skip -1 with gzip",
            good.replace("encoding: raw", "encoding: gzip") + "byte skip: -1\n",
            gzip(&le),
            &["byte skip"],
        ),
        (
            "byte skip -2",
            good.to_string() + "byte skip: -2\n",
            le.clone(),
            &["byte skip"],
        ),
        (
            "bad spacings",
            good.to_string() + "spacings: 1 x 1\n",
            le.clone(),
            &["spacings", "x"],
        ),
        (
            "zero spacing",
            good.to_string() + "spacings: 1 0 1\n",
            le.clone(),
            &["spacing"],
        ),
        (
            "bad space directions",
            good.to_string() + "space directions: (1,0,0) (0,1,0\n",
            le.clone(),
            &["space directions"],
        ),
        (
            "short data",
            good.to_string(),
            le[..le.len() - 1].to_vec(),
            &["truncated"],
        ),
        (
            "short gzip data",
            good.replace("encoding: raw", "encoding: gzip"),
            gzip(&le[..50]),
            &["truncated"],
        ),
        (
            "corrupt gzip data",
            good.replace("encoding: raw", "encoding: gzip"),
            vec![0x1f, 0x8b, 8, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
            &[],
        ),
        (
            "duplicate field",
            good.to_string() + "sizes: 4 5 3\n",
            le.clone(),
            &["twice"],
        ),
        (
            "missing colon",
            good.to_string() + "sizes 4 5 3\n",
            le.clone(),
            &["malformed"],
        ),
        (
            "multi-file",
            good.to_string() + "data file: slice%03d.raw 1 3 1\n",
            vec![],
            &["unsupported", "data file"],
        ),
        (
            "list",
            good.to_string() + "data file: LIST\nslice1.raw\n",
            vec![],
            &["unsupported", "LIST"],
        ),
    ];
    for (i, (name, head, data, parts)) in cases.into_iter().enumerate() {
        let p = dir.path().join(format!("bad{i}.nrrd"));
        write(&p, &[head.as_bytes(), b"\n", &data]);
        expect_error(name, &p, &p, parts);
    }
    // No blank line and no data file.
    let p = dir.path().join("noend.nrrd");
    fs::write(&p, good).unwrap();
    expect_error("no blank line", &p, &p, &["data file"]);
    // Detached: missing data file (the error names the header and the data file).
    let p = dir.path().join("missing.nhdr");
    fs::write(&p, format!("{good}data file: nowhere.raw\n")).unwrap();
    expect_error("missing data file", &p, &p, &["nowhere.raw"]);
    // Detached: short data file (the error names the data file).
    let p = dir.path().join("short.nhdr");
    fs::write(dir.path().join("short.raw"), &le[..10]).unwrap();
    fs::write(&p, format!("{good}data file: short.raw\n")).unwrap();
    expect_error(
        "short data file",
        &p,
        &dir.path().join("short.raw"),
        &["truncated"],
    );
    // A binary file with a NRRD name.
    let p = dir.path().join("binary.nrrd");
    fs::write(&p, vec![0u8; 3 << 20]).unwrap();
    expect_error("binary file", &p, &p, &["not a NRRD"]);
    let p = dir.path().join("empty.nrrd");
    fs::write(&p, b"").unwrap();
    expect_error("empty file", &p, &p, &["not a NRRD"]);
    let p = dir.path().join("absent.nrrd");
    expect_error("absent file", &p, &p, &[]);
}

// ---------------------------------------------------------------- MetaImage

fn met_type(ty: VoxelType) -> &'static str {
    match ty {
        VoxelType::U8 => "MET_UCHAR",
        VoxelType::U16 => "MET_USHORT",
        VoxelType::I16 => "MET_SHORT",
        VoxelType::F32 => "MET_FLOAT",
    }
}

fn mhd_header(
    v: &RawVolume,
    order: ByteOrder,
    compressed: bool,
    extra: &str,
    data_file: &str,
) -> String {
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = {}\nCompressedData = {}\n{extra}TransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = -1 2.5 0\nElementSpacing = {} {} {}\nDimSize = {}\nElementType = {}\nElementDataFile = {data_file}\n",
        if order == ByteOrder::Big { "True" } else { "False" },
        if compressed { "True" } else { "False" },
        v.meta.spacing[0],
        v.meta.spacing[1],
        v.meta.spacing[2],
        dims_str(v),
        met_type(v.voxel_type())
    )
}

#[test]
fn metaimage_local_and_detached() {
    let dir = tempfile::tempdir().unwrap();
    let mut n = 0;
    for ty in VOXEL_TYPES {
        for order in ORDERS {
            for compressed in [false, true] {
                n += 1;
                let v = vol(ty, [3, 4, 5], [0.25, 0.5, 4.0], n);
                let data = if compressed {
                    zlib(&v.bytes_in(order))
                } else {
                    v.bytes_in(order)
                };
                let what = format!("{ty} {order:?} compressed={compressed}");
                let p = dir.path().join(format!("l{n}.mha"));
                write(
                    &p,
                    &[
                        mhd_header(&v, order, compressed, "", "LOCAL").as_bytes(),
                        &data,
                    ],
                );
                expect_volume(&format!(".mha {what}"), &p, &v);
                fs::write(dir.path().join(format!("d{n}.raw")), &data).unwrap();
                let p = dir.path().join(format!("d{n}.mhd"));
                fs::write(
                    &p,
                    mhd_header(&v, order, compressed, "", &format!("d{n}.raw")),
                )
                .unwrap();
                expect_volume(&format!(".mhd {what}"), &p, &v);
            }
        }
    }
}

#[test]
fn metaimage_variants() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::I16, [5, 2, 3], [1.0, 2.0, 3.0], 11);
    let le = v.bytes_in(ByteOrder::Little);
    let be = v.bytes_in(ByteOrder::Big);
    let spacing = "ElementSpacing = 1 2 3\n";
    let core = "NDims = 3\nDimSize = 5 2 3\nElementType = MET_SHORT\n";
    // (name, header without ElementDataFile, data-file name, file bytes after the header or of the data file)
    let cases: Vec<(&str, String, &str, Vec<u8>)> = vec![
        ("ElementSize only", format!("{core}ElementSize = 1 2 3\n"), "LOCAL", le.clone()),
        ("spacing preferred to size", format!("{core}ElementSize = 9 9 9\n{spacing}"), "LOCAL", le.clone()),
        ("ElementByteOrderMSB", format!("{core}{spacing}ElementByteOrderMSB = True\n"), "LOCAL", be.clone()),
        ("keys in other case", "ndims = 3\ndimsize = 5 2 3\nelementtype = met_short\nelementspacing = 1 2 3\nbinarydatabyteordermsb = true\n".to_string(), "local", be.clone()),
        ("HeaderSize detached", format!("{core}{spacing}HeaderSize = 7\n"), "hs.raw", [&b"JUNK123"[..], &le].concat()),
        ("HeaderSize -1 detached", format!("{core}{spacing}HeaderSize = -1\n"), "hsm.raw", [&b"anything"[..], &le].concat()),
        ("HeaderSize -1 local", format!("{core}{spacing}HeaderSize = -1\n"), "LOCAL", [&b"anything"[..], &le].concat()),
        ("compressed gzip", format!("{core}{spacing}CompressedData = True\nCompressedDataSize = 999\n"), "LOCAL", gzip(&le)),
        ("compressed with HeaderSize", format!("{core}{spacing}CompressedData = True\nHeaderSize = 3\n"), "chs.raw", [&b"abc"[..], &zlib(&le)].concat()),
        ("4-D with last size 1", "NDims = 4\nDimSize = 5 2 3 1\nElementType = MET_SHORT\nElementSpacing = 1 2 3 1\n".to_string(), "LOCAL", le.clone()),
        ("CRLF and blank lines", format!("{core}\n{spacing}").replace('\n', "\r\n"), "LOCAL", le.clone()),
        ("no spacing", core.to_string(), "LOCAL", le.clone()),
    ];
    for (i, (name, head, file, data)) in cases.into_iter().enumerate() {
        let want = v.clone().with_spacing(
            if head.to_lowercase().contains("elementspacing") || head.contains("ElementSize") {
                v.meta.spacing
            } else {
                [1.0; 3]
            },
        );
        let nl = if head.contains("\r\n") { "\r\n" } else { "\n" };
        let p = if file.eq_ignore_ascii_case("LOCAL") {
            let p = dir.path().join(format!("v{i}.mha"));
            write(
                &p,
                &[
                    head.as_bytes(),
                    format!("ElementDataFile = {file}{nl}").as_bytes(),
                    &data,
                ],
            );
            p
        } else {
            fs::write(dir.path().join(file), &data).unwrap();
            let p = dir.path().join(format!("v{i}.mhd"));
            fs::write(&p, format!("{head}ElementDataFile = {file}\n")).unwrap();
            p
        };
        expect_volume(name, &p, &want);
    }
}

#[test]
fn metaimage_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let le = vol(VoxelType::U8, [4, 3, 2], [1.0; 3], 1).bytes;
    let good = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_UCHAR\n";
    let cases: Vec<(&str, String, Vec<u8>, &[&str])> = vec![
        (
            "no DimSize",
            good.replace("DimSize = 4 3 2\n", ""),
            le.clone(),
            &["DimSize"],
        ),
        (
            "no NDims",
            good.replace("NDims = 3\n", ""),
            le.clone(),
            &["NDims"],
        ),
        (
            "no ElementType",
            good.replace("ElementType = MET_UCHAR\n", ""),
            le.clone(),
            &["ElementType"],
        ),
        (
            "NDims 2",
            good.replace("NDims = 3", "NDims = 2")
                .replace("4 3 2", "12 2"),
            le.clone(),
            &["NDims = 2"],
        ),
        (
            "NDims x",
            good.replace("NDims = 3", "NDims = three"),
            le.clone(),
            &["NDims"],
        ),
        (
            "DimSize count",
            good.replace("4 3 2", "4 3"),
            le.clone(),
            &["DimSize", "expected 3"],
        ),
        (
            "DimSize number",
            good.replace("4 3 2", "4 3 2.5"),
            le.clone(),
            &["2.5"],
        ),
        (
            "DimSize zero",
            good.replace("4 3 2", "4 0 2"),
            le.clone(),
            &["at least 1"],
        ),
        (
            "4-D",
            good.replace("NDims = 3", "NDims = 4")
                .replace("4 3 2", "4 3 2 2"),
            le.clone(),
            &["unsupported", "4-D"],
        ),
        (
            "MET_DOUBLE",
            good.replace("MET_UCHAR", "MET_DOUBLE"),
            le.clone(),
            &["unsupported", "MET_DOUBLE"],
        ),
        (
            "MET_CHAR",
            good.replace("MET_UCHAR", "MET_CHAR"),
            le.clone(),
            &["unsupported", "MET_CHAR"],
        ),
        (
            "unknown type",
            good.replace("MET_UCHAR", "MET_WHATEVER"),
            le.clone(),
            &["MET_WHATEVER"],
        ),
        (
            "channels",
            good.to_string() + "ElementNumberOfChannels = 3\n",
            le.clone(),
            &["unsupported", "channels"],
        ),
        (
            "bad spacing",
            good.to_string() + "ElementSpacing = 1 1\n",
            le.clone(),
            &["ElementSpacing"],
        ),
        (
            "zero spacing",
            good.to_string() + "ElementSpacing = 1 0 1\n",
            le.clone(),
            &["spacing"],
        ),
        (
            "bad bool",
            good.to_string() + "BinaryDataByteOrderMSB = Maybe\n",
            le.clone(),
            &["Maybe"],
        ),
        (
            "bad HeaderSize",
            good.to_string() + "HeaderSize = -5\n",
            le.clone(),
            &["HeaderSize"],
        ),
        (
            "HeaderSize -1 compressed",
            good.to_string() + "CompressedData = True\nHeaderSize = -1\n",
            zlib(&le),
            &["HeaderSize"],
        ),
        (
            "not key = value",
            good.to_string() + "what is this\n",
            le.clone(),
            &["Key = Value"],
        ),
        (
            "short data",
            good.to_string(),
            le[..20].to_vec(),
            &["truncated"],
        ),
        (
            "short compressed data",
            good.to_string() + "CompressedData = True\n",
            zlib(&le[..20]),
            &["truncated"],
        ),
    ];
    for (i, (name, head, data, parts)) in cases.into_iter().enumerate() {
        let p = dir.path().join(format!("bad{i}.mha"));
        write(&p, &[head.as_bytes(), b"ElementDataFile = LOCAL\n", &data]);
        expect_error(name, &p, &p, parts);
    }
    let cases: Vec<(&str, String, &[&str])> = vec![
        ("no ElementDataFile", good.to_string(), &["ElementDataFile"]),
        (
            "LIST",
            good.to_string() + "ElementDataFile = LIST\na.raw\nb.raw\n",
            &["unsupported", "LIST"],
        ),
        (
            "pattern",
            good.to_string() + "ElementDataFile = slice%03d.raw 1 2 1\n",
            &["unsupported", "%03d"],
        ),
        (
            "missing data file",
            good.to_string() + "ElementDataFile = nowhere.raw\n",
            &["nowhere.raw"],
        ),
        ("empty", String::new(), &["empty"]),
    ];
    for (i, (name, head, parts)) in cases.into_iter().enumerate() {
        let p = dir.path().join(format!("bad{i}.mhd"));
        fs::write(&p, head).unwrap();
        expect_error(name, &p, &p, parts);
    }
    let p = dir.path().join("short.mhd");
    fs::write(dir.path().join("short.raw"), &le[..23]).unwrap();
    fs::write(&p, format!("{good}ElementDataFile = short.raw\n")).unwrap();
    expect_error(
        "short data file",
        &p,
        &dir.path().join("short.raw"),
        &["truncated"],
    );
}

// ---------------------------------------------------------------- NIfTI-1

/// Fields of a hand-written NIfTI-1 header.
#[derive(Clone)]
struct Nii {
    dim: [i16; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f32; 8],
    vox_offset: f32,
    scl_slope: f32,
    scl_inter: f32,
    qform_code: i16,
    sform_code: i16,
    qoffset: [f32; 3],
    srow_t: [f32; 3],
    magic: [u8; 4],
    sizeof_hdr: i32,
}

fn nii_code(ty: VoxelType) -> (i16, i16) {
    match ty {
        VoxelType::U8 => (2, 8),
        VoxelType::U16 => (512, 16),
        VoxelType::I16 => (4, 16),
        VoxelType::F32 => (16, 32),
    }
}

impl Nii {
    fn for_vol(v: &RawVolume) -> Nii {
        let (datatype, bitpix) = nii_code(v.voxel_type());
        Nii {
            dim: [
                3,
                v.meta.dims[0] as i16,
                v.meta.dims[1] as i16,
                v.meta.dims[2] as i16,
                1,
                1,
                1,
                1,
            ],
            datatype,
            bitpix,
            pixdim: [
                1.0,
                v.meta.spacing[0] as f32,
                v.meta.spacing[1] as f32,
                v.meta.spacing[2] as f32,
                1.0,
                1.0,
                1.0,
                1.0,
            ],
            vox_offset: 352.0,
            scl_slope: 1.0,
            scl_inter: 0.0,
            qform_code: 1,
            sform_code: 0,
            qoffset: [-10.0, 20.0, 30.5],
            srow_t: [0.0; 3],
            magic: *b"n+1\0",
            sizeof_hdr: 348,
        }
    }

    /// The 348-byte header, 4 extension bytes and padding up to `vox_offset`.
    fn encode(&self, order: ByteOrder) -> Vec<u8> {
        let mut b = vec![0u8; 348];
        let big = order == ByteOrder::Big;
        let i16b = |v: i16| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let i32b = |v: i32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let f32b = |v: f32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        b[0..4].copy_from_slice(&i32b(self.sizeof_hdr));
        b[38] = b'r'; // regular
        for (i, d) in self.dim.iter().enumerate() {
            b[40 + 2 * i..42 + 2 * i].copy_from_slice(&i16b(*d));
        }
        b[70..72].copy_from_slice(&i16b(self.datatype));
        b[72..74].copy_from_slice(&i16b(self.bitpix));
        for (i, p) in self.pixdim.iter().enumerate() {
            b[76 + 4 * i..80 + 4 * i].copy_from_slice(&f32b(*p));
        }
        b[108..112].copy_from_slice(&f32b(self.vox_offset));
        b[112..116].copy_from_slice(&f32b(self.scl_slope));
        b[116..120].copy_from_slice(&f32b(self.scl_inter));
        b[123] = 2; // xyzt_units: mm
        b[252..254].copy_from_slice(&i16b(self.qform_code));
        b[254..256].copy_from_slice(&i16b(self.sform_code));
        for a in 0..3 {
            b[268 + 4 * a..272 + 4 * a].copy_from_slice(&f32b(self.qoffset[a]));
            // srow_x/y/z at 280/296/312, translation is the fourth element.
            b[280 + 16 * a + 12..280 + 16 * a + 16].copy_from_slice(&f32b(self.srow_t[a]));
        }
        b[344..348].copy_from_slice(&self.magic);
        b.extend([0u8; 4]); // no extensions
        if self.vox_offset.is_finite() && self.vox_offset as usize > b.len() {
            b.resize(self.vox_offset as usize, 0xee);
        }
        b
    }
}

#[test]
fn nifti_types_orders_and_gzip() {
    let dir = tempfile::tempdir().unwrap();
    let mut n = 0;
    for ty in VOXEL_TYPES {
        for order in ORDERS {
            n += 1;
            let v = vol(ty, [6, 4, 3], [0.8, 0.8, 1.5], n);
            let file = [Nii::for_vol(&v).encode(order), v.bytes_in(order)].concat();
            let p = dir.path().join(format!("v{n}.nii"));
            fs::write(&p, &file).unwrap();
            expect_volume(&format!(".nii {ty} {order:?}"), &p, &v);
            let p = dir.path().join(format!("v{n}.nii.gz"));
            fs::write(&p, gzip(&file)).unwrap();
            expect_volume(&format!(".nii.gz {ty} {order:?}"), &p, &v);
        }
    }
}

#[test]
fn nifti_variants() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::U16, [5, 3, 2], [2.0, 1.0, 0.5], 4);
    let edits: Vec<(&str, Edit<Nii>)> = vec![
        (
            "vox_offset 416",
            Box::new(|h: &mut Nii| h.vox_offset = 416.0),
        ),
        (
            "dim[0] 4 with dim[4] 1",
            Box::new(|h: &mut Nii| h.dim[0] = 4),
        ),
        (
            "dim[0] 5 with extra dims 1",
            Box::new(|h: &mut Nii| h.dim[0] = 5),
        ),
        (
            "negative pixdim",
            Box::new(|h: &mut Nii| h.pixdim[1] = -2.0),
        ),
        ("scl_slope 0", Box::new(|h: &mut Nii| h.scl_slope = 0.0)),
        (
            "scl_slope 0 with an intercept (ignored)",
            Box::new(|h: &mut Nii| (h.scl_slope, h.scl_inter) = (0.0, 5.0)),
        ),
        (
            "sform only",
            Box::new(|h: &mut Nii| {
                (h.qform_code, h.sform_code, h.srow_t) = (0, 2, [1.0, 2.0, 3.0])
            }),
        ),
    ];
    for (i, (name, edit)) in edits.into_iter().enumerate() {
        for order in ORDERS {
            let mut h = Nii::for_vol(&v);
            edit(&mut h);
            let file = [h.encode(order), v.bytes_in(order)].concat();
            let p = dir.path().join(format!("v{i}{order:?}.nii"));
            fs::write(&p, &file).unwrap();
            expect_volume(&format!("{name} {order:?}"), &p, &v);
            let p = dir.path().join(format!("v{i}{order:?}.nii.gz"));
            fs::write(&p, gzip(&file)).unwrap();
            expect_volume(&format!("{name} {order:?} gz"), &p, &v);
        }
    }
    // The origin (informational) follows the qform offset, else the sform translation.
    let p = dir.path().join("v0Little.nii");
    assert_eq!(
        input::open(&p, &RawOptions::default())
            .unwrap()
            .meta()
            .origin,
        [-10.0, 20.0, 30.5]
    );
    let p = dir.path().join("v6Big.nii");
    assert_eq!(
        input::open(&p, &RawOptions::default())
            .unwrap()
            .meta()
            .origin,
        [1.0, 2.0, 3.0]
    );
}

#[test]
fn nifti_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::I16, [4, 3, 2], [1.0; 3], 2);
    let edits: Vec<(&str, Edit<Nii>, &[&str])> = vec![
        (
            "int32",
            Box::new(|h: &mut Nii| (h.datatype, h.bitpix) = (8, 32)),
            &["unsupported", "Int32"],
        ),
        (
            "float64",
            Box::new(|h: &mut Nii| (h.datatype, h.bitpix) = (64, 64)),
            &["unsupported", "Float64"],
        ),
        (
            "rgb24",
            Box::new(|h: &mut Nii| (h.datatype, h.bitpix) = (128, 24)),
            &["unsupported", "Rgb24"],
        ),
        (
            "unknown datatype",
            Box::new(|h: &mut Nii| h.datatype = 3),
            &["datatype", "3"],
        ),
        (
            "dim[0] 2",
            Box::new(|h: &mut Nii| h.dim[0] = 2),
            &["dim[0] = 2"],
        ),
        (
            "dim[0] 0",
            Box::new(|h: &mut Nii| h.dim[0] = 0),
            &["dim[0] = 0"],
        ),
        (
            "dim[4] 2",
            Box::new(|h: &mut Nii| (h.dim[0], h.dim[4]) = (4, 2)),
            &["unsupported", "dim[4] = 2"],
        ),
        (
            "dim[2] 0",
            Box::new(|h: &mut Nii| h.dim[2] = 0),
            &["dim[2] = 0"],
        ),
        (
            "dim[3] negative",
            Box::new(|h: &mut Nii| h.dim[3] = -4),
            &["dim[3] = -4"],
        ),
        (
            "scaled",
            Box::new(|h: &mut Nii| h.scl_slope = 2.0),
            &["unsupported", "scl_slope = 2"],
        ),
        (
            "offset",
            Box::new(|h: &mut Nii| h.scl_inter = -1024.0),
            &["unsupported", "scl_inter = -1024"],
        ),
        (
            "pixdim 0",
            Box::new(|h: &mut Nii| h.pixdim[2] = 0.0),
            &["pixdim[2] = 0"],
        ),
        (
            "pixdim inf",
            Box::new(|h: &mut Nii| h.pixdim[3] = f32::INFINITY),
            &["pixdim[3]"],
        ),
        (
            "vox_offset too small",
            Box::new(|h: &mut Nii| h.vox_offset = 100.0),
            &["vox_offset"],
        ),
        (
            "vox_offset fractional",
            Box::new(|h: &mut Nii| h.vox_offset = 352.5),
            &["vox_offset"],
        ),
        (
            "magic",
            Box::new(|h: &mut Nii| h.magic = *b"abc\0"),
            &["not a NIfTI-1"],
        ),
        (
            "header/image pair",
            Box::new(|h: &mut Nii| h.magic = *b"ni1\0"),
            &["unsupported", ".img"],
        ),
        (
            "sizeof_hdr",
            Box::new(|h: &mut Nii| h.sizeof_hdr = 123),
            &["sizeof_hdr"],
        ),
        (
            "NIfTI-2",
            Box::new(|h: &mut Nii| h.sizeof_hdr = 540),
            &["unsupported", "NIfTI-2"],
        ),
    ];
    for (i, (name, edit, parts)) in edits.into_iter().enumerate() {
        let mut h = Nii::for_vol(&v);
        edit(&mut h);
        for order in ORDERS {
            let file = [h.encode(order), v.bytes_in(order)].concat();
            let p = dir.path().join(format!("bad{i}{order:?}.nii"));
            fs::write(&p, &file).unwrap();
            expect_error(&format!("{name} {order:?}"), &p, &p, parts);
            let p = dir.path().join(format!("bad{i}{order:?}.nii.gz"));
            fs::write(&p, gzip(&file)).unwrap();
            expect_error(&format!("{name} {order:?} gz"), &p, &p, parts);
        }
    }
    let good = [Nii::for_vol(&v).encode(ByteOrder::Little), v.bytes.clone()].concat();
    for (name, bytes, parts) in [
        ("short header", good[..200].to_vec(), &["too short"][..]),
        ("tiny file", good[..2].to_vec(), &["too short"][..]),
        (
            "short data",
            good[..good.len() - 3].to_vec(),
            &["truncated"][..],
        ),
        ("header only", good[..352].to_vec(), &["truncated"][..]),
    ] {
        let p = dir.path().join(format!("{}.nii", name.replace(' ', "_")));
        fs::write(&p, &bytes).unwrap();
        expect_error(name, &p, &p, parts);
        let p = dir
            .path()
            .join(format!("{}.nii.gz", name.replace(' ', "_")));
        fs::write(&p, gzip(&bytes)).unwrap();
        expect_error(&format!("{name} gz"), &p, &p, parts);
    }
}

// ---------------------------------------------------------------- shared reference data

fn compare_with_raw(header: &Path, raw: &Path, ty: VoxelType, dims: [u64; 3], spacing: [f64; 3]) {
    let (src, slices) = read_all(header).unwrap_or_else(|e| panic!("{e}"));
    let m = src.meta();
    assert_eq!(
        (m.dims, m.voxel_type, m.spacing),
        (dims, ty, spacing),
        "{}",
        header.display()
    );
    let raw_bytes = fs::read(raw).unwrap();
    let got = slices.concat();
    assert_eq!(got.len(), raw_bytes.len(), "{}: size", header.display());
    if let Some(i) = got.iter().zip(&raw_bytes).position(|(a, b)| a != b) {
        let d = got.iter().zip(&raw_bytes).filter(|(a, b)| a != b).count();
        panic!(
            "{} differs from {} at byte {i} ({d} bytes differ)",
            header.display(),
            raw.display()
        );
    }
}

#[test]
fn shared_reference_files_match_raw() {
    let Some(d) = shared_files_or_skip(
        "shared_reference_files_match_raw",
        &[
            "formats/HeadMRVolume.mhd",
            "formats/HeadMRVolume.raw",
            "raw/headmr_48x62x42_uint8.raw",
            "formats/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz",
            "raw/mni152_2009a_t1_197x233x189_uint8.raw",
        ],
    ) else {
        return;
    };
    compare_with_raw(
        &d.join("formats/HeadMRVolume.mhd"),
        &d.join("raw/headmr_48x62x42_uint8.raw"),
        VoxelType::U8,
        [48, 62, 42],
        [4.0; 3],
    );
    compare_with_raw(
        &d.join("formats/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz"),
        &d.join("raw/mni152_2009a_t1_197x233x189_uint8.raw"),
        VoxelType::U8,
        [197, 233, 189],
        [1.0; 3],
    );
}

#[test]
fn raw_still_works() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::F32, [3, 3, 3], [1.0, 1.0, 2.0], 5);
    let p = dir.path().join("v.raw");
    fs::write(&p, v.bytes_in(ByteOrder::Big)).unwrap();
    let raw = RawOptions {
        dims: Some(v.meta.dims),
        voxel_type: Some(v.voxel_type()),
        spacing: Some(v.meta.spacing),
        byte_order: ByteOrder::Big,
    };
    let mut src = input::open(&p, &raw).unwrap();
    let mut got = vec![0u8; v.bytes.len()];
    let sb = src.meta().slice_bytes();
    for z in 0..3 {
        src.read_slice(&mut got[z * sb..(z + 1) * sb]).unwrap();
    }
    assert_eq!(got, v.bytes);
    let e = input::open(&p, &RawOptions::default())
        .err()
        .expect("raw needs dims");
    assert!(e.to_string().contains("v.raw"), "{e}");
}
