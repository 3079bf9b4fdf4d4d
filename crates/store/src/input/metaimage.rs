//! MetaImage input: `.mhd` (detached, `ElementDataFile` relative to the header's directory) and
//! `.mha` (`ElementDataFile = LOCAL`, the data follows that line).
//!
//! Supported: `NDims = 3`, 2 (one slice), or 4 with time as the last axis (`--time T` picks one
//! volume),
//! `DimSize`, `ElementType` MET_CHAR / MET_UCHAR / MET_SHORT / MET_USHORT / MET_INT / MET_UINT /
//! MET_LONG / MET_ULONG (32-bit) / MET_LONG_LONG / MET_ULONG_LONG / MET_FLOAT / MET_DOUBLE,
//! converted by the rule of [`crate::sample`], `ElementSpacing` (else `ElementSize`),
//! `Offset` / `Origin` / `Position`, `BinaryDataByteOrderMSB` / `ElementByteOrderMSB`,
//! `CompressedData` (zlib, or gzip recognised by its magic), `HeaderSize` (-1: the data are the
//! last bytes of the file). Keys are matched case-insensitively. `ElementDataFile = LIST` and
//! file-pattern forms are not supported. A rotated `TransformMatrix` (also `Rotation`,
//! `Orientation`) is not applied: the volume is converted in its index frame, with a note.

use std::collections::HashMap;
use std::path::Path;

use super::{
    format_err, parse_numbers, resolve_data_file, rotation_note, unsupported, ByteOrder,
    Compression, DataLayout, HeaderLines, HeaderOptions, HeaderSource, Skip,
};
use crate::converted::SampleMeta;
use crate::error::{excerpt, InputError};
use crate::sample::{SampleType, Scaling};

fn boolean(path: &Path, key: &str, v: &str) -> Result<bool, InputError> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" | "yes" => Ok(true),
        "false" | "0" | "no" => Ok(false),
        _ => Err(format_err(
            path,
            format!("`{key} = {}`: expected True or False", excerpt(v)),
        )),
    }
}

/// Opens a MetaImage volume (`.mhd` or `.mha`) as a slice stream.
pub fn open_metaimage(path: &Path, opts: &HeaderOptions) -> Result<HeaderSource, InputError> {
    let bad = |what: String| format_err(path, what);
    let mut lines = HeaderLines::open(path)?;
    // Keys in lower case → (key as written, value).
    let mut map: HashMap<String, (String, String)> = HashMap::new();
    let mut data_file = None;
    let mut line_no = 0;
    while let Some(line) = lines.next_line()? {
        line_no += 1;
        if line.trim().is_empty() {
            continue;
        }
        let Some(eq) = line.find('=') else {
            return Err(bad(format!(
                "header line {line_no} (`{}`) is not `Key = Value`",
                excerpt(&line)
            )));
        };
        let key = line[..eq].trim().to_string();
        let value = line[eq + 1..].trim().to_string();
        if key.eq_ignore_ascii_case("ElementDataFile") {
            data_file = Some((value, lines.pos()));
            break;
        }
        map.insert(key.to_ascii_lowercase(), (key, value));
    }
    if map.is_empty() && data_file.is_none() {
        return Err(bad("empty MetaImage header".into()));
    }
    let (data_name, local_start) = data_file.ok_or_else(|| {
        bad("MetaImage header has no `ElementDataFile` (it must be the last key)".into())
    })?;
    let get = |k: &str| map.get(&k.to_ascii_lowercase()).map(|(_, v)| v.as_str());
    let require = |k: &str| get(k).ok_or_else(|| bad(format!("MetaImage header has no `{k}`")));

    if let Some(n) = get("ElementNumberOfChannels") {
        if n != "1" {
            return Err(unsupported(
                path,
                format!(
                    "ElementNumberOfChannels = {} (only scalar volumes)",
                    excerpt(n)
                ),
            ));
        }
    }
    let ndims: usize = require("NDims")?.parse().map_err(|_| {
        bad(format!(
            "`NDims = {}` is not a number",
            excerpt(get("NDims").unwrap_or(""))
        ))
    })?;
    if !(2..=4).contains(&ndims) {
        return Err(bad(format!(
            "NDims = {ndims}: only 2-D images, 3-D volumes and 4-D time series are supported"
        )));
    }
    let sizes: Vec<u64> = parse_numbers(path, "DimSize", require("DimSize")?, ndims)?;
    // A 2-D image is one slice; its third axis has size 1 and spacing 1.
    let dims = [sizes[0], sizes[1], if ndims == 2 { 1 } else { sizes[2] }];
    let volumes = if ndims == 4 { sizes[3] } else { 1 };

    let et = require("ElementType")?;
    let ty = match et.to_ascii_uppercase().as_str() {
        "MET_CHAR" => SampleType::I8,
        "MET_UCHAR" => SampleType::U8,
        "MET_SHORT" => SampleType::I16,
        "MET_USHORT" => SampleType::U16,
        "MET_INT" | "MET_LONG" => SampleType::I32,
        "MET_UINT" | "MET_ULONG" => SampleType::U32,
        "MET_LONG_LONG" => SampleType::I64,
        "MET_ULONG_LONG" => SampleType::U64,
        "MET_FLOAT" => SampleType::F32,
        "MET_DOUBLE" => SampleType::F64,
        "MET_UCHAR_ARRAY" | "MET_USHORT_ARRAY" | "MET_SHORT_ARRAY" | "MET_FLOAT_ARRAY"
        | "MET_CHAR_ARRAY" | "MET_INT_ARRAY" | "MET_UINT_ARRAY" | "MET_DOUBLE_ARRAY" => {
            return Err(unsupported(
                path,
                format!(
                    "ElementType {et}: vector voxels become channels once stores hold channels"
                ),
            ))
        }
        _ => return Err(bad(format!("unknown ElementType `{}`", excerpt(et)))),
    };
    let mut notes = Vec::new();
    for key in ["TransformMatrix", "Rotation", "Orientation"] {
        if let Some(v) = get(key) {
            let m: Vec<f64> = parse_numbers(path, key, v, ndims * ndims)?;
            // Column c of the matrix (row-major, ndims × ndims), the z axis of a 2-D image
            // along z.
            let at = |r: usize, c: usize| match (r < ndims, c < ndims) {
                (true, true) => m[r * ndims + c],
                _ => f64::from(u8::from(r == c)),
            };
            let dirs = std::array::from_fn(|c| std::array::from_fn(|r| at(r, c)));
            notes.extend(rotation_note(&format!("`{key}`"), &dirs));
            break;
        }
    }

    let three = |key: &str| -> Result<Option<[f64; 3]>, InputError> {
        match get(key) {
            None => Ok(None),
            Some(v) => {
                let n: Vec<f64> = parse_numbers(path, key, v, ndims)?;
                if ndims == 2 {
                    return Ok(Some([
                        n[0],
                        n[1],
                        if key == "ElementSpacing" || key == "ElementSize" {
                            1.0
                        } else {
                            0.0
                        },
                    ]));
                }
                Ok(Some([n[0], n[1], n[2]]))
            }
        }
    };
    let spacing = match three("ElementSpacing")? {
        Some(s) => s,
        None => three("ElementSize")?.unwrap_or([1.0; 3]),
    }
    .map(f64::abs);
    let origin = three("Offset")?
        .or(three("Origin")?)
        .or(three("Position")?)
        .unwrap_or([0.0; 3]);

    let msb = match get("BinaryDataByteOrderMSB").or(get("ElementByteOrderMSB")) {
        None => false,
        Some(v) => boolean(path, "BinaryDataByteOrderMSB", v)?,
    };
    let order = if msb {
        ByteOrder::Big
    } else {
        ByteOrder::Little
    };
    let compression = match get("CompressedData") {
        Some(v) if boolean(path, "CompressedData", v)? => Compression::Zlib,
        _ => Compression::None,
    };
    let skip = match get("HeaderSize") {
        None => Skip::Bytes(0),
        Some(v) => match v.parse::<i64>() {
            Ok(-1) if compression == Compression::None => Skip::AtEnd,
            Ok(-1) => {
                return Err(bad(
                    "`HeaderSize = -1` is only valid for uncompressed data".into()
                ))
            }
            Ok(n) if n >= 0 => Skip::Bytes(n as u64),
            _ => {
                return Err(bad(format!(
                    "`HeaderSize = {}` must be -1 or a non-negative integer",
                    excerpt(v)
                )))
            }
        },
    };
    // Compressed: HeaderSize bytes of the file precede the compressed stream.
    let (skip, before) = match (compression, skip) {
        (Compression::None, s) => (s, 0),
        (_, Skip::Bytes(n)) => (Skip::Bytes(0), n),
        (_, Skip::AtEnd) => unreachable!("rejected above"),
    };

    let toks: Vec<&str> = data_name.split_whitespace().collect();
    let (data, start) = if data_name.eq_ignore_ascii_case("LOCAL") {
        (path.to_path_buf(), local_start)
    } else if toks.is_empty() {
        return Err(bad("`ElementDataFile` is empty".into()));
    } else if toks[0].eq_ignore_ascii_case("LIST") || (toks.len() >= 3 && toks[0].contains('%')) {
        return Err(unsupported(
            path,
            format!(
                "`ElementDataFile = {}` (file lists and patterns); only a single data file or LOCAL",
                excerpt(&data_name)
            ),
        ));
    } else {
        (resolve_data_file(path, &data_name)?, 0)
    };
    let meta = SampleMeta {
        dims,
        sample: ty,
        spacing,
        origin,
    };
    let layout = DataLayout {
        header: path,
        data: &data,
        offset: start + before,
        skip,
        compression,
        meta,
        order,
        volumes,
    };
    Ok(layout.open(Scaling::IDENTITY, opts)?.with_notes(notes))
}
