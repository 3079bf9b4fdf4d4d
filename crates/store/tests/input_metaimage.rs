//! MetaImage through `input::open`: small volumes written in every supported variant (`.mha`
//! and `.mhd`, raw, zlib and gzip, every type and byte order) must stream back as the expected
//! little-endian voxels with the right meta; malformed headers must give an error naming the
//! file.

use std::fs;

use brickcast_store::input::ByteOrder;
use brickcast_store::VoxelType;
use brickcast_testkit::{RawVolume, VOXEL_TYPES};

mod inputs;

use inputs::*;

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
            "NDims 5",
            good.replace("NDims = 3", "NDims = 5")
                .replace("4 3 2", "2 2 2 3 1"),
            le.clone(),
            &["NDims = 5"],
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
            // Time is the fourth axis: the file holds one of the two volumes.
            &["truncated", "expected 48"],
        ),
        (
            "MET_DOUBLE",
            good.replace("MET_UCHAR", "MET_DOUBLE"),
            le.clone(),
            &["truncated", "expected 192"],
        ),
        (
            "vector voxels",
            good.replace("MET_UCHAR", "MET_FLOAT_ARRAY"),
            le.clone(),
            &["unsupported", "channels"],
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
