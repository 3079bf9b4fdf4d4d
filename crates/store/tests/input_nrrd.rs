//! NRRD through `input::open`: small volumes written in every supported variant (attached and
//! detached, raw and gzip, every type and byte order) must stream back as the expected
//! little-endian voxels with the right meta; malformed headers must give an error naming the
//! file.

use std::fs;

use brickcast_store::input::ByteOrder;
use brickcast_store::VoxelType;
use brickcast_testkit::VOXEL_TYPES;

mod inputs;

use inputs::*;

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
            "dimension 5",
            good.replace("dimension: 3", "dimension: 5")
                .replace("4 5 3", "2 2 5 3 1"),
            le.clone(),
            &["dimension 5"],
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
            // double is read now: these are ushort bytes, a quarter of what it needs.
            &["truncated"],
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
            &["ascii value 0", "not a number"],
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
            &["corrupt"],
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
