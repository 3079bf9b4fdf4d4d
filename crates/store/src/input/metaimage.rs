//! MetaImage input: `.mhd` (detached, `ElementDataFile` relative to the header's directory) and
//! `.mha` (`ElementDataFile = LOCAL`, the data follows that line).
//!
//! Supported: `NDims = 3` (or 4 with a last `DimSize` of 1), `DimSize`, `ElementType`
//! MET_UCHAR / MET_USHORT / MET_SHORT / MET_FLOAT, `ElementSpacing` (else `ElementSize`),
//! `Offset` / `Origin` / `Position`, `BinaryDataByteOrderMSB` / `ElementByteOrderMSB`,
//! `CompressedData` (zlib, or gzip recognised by its magic), `HeaderSize` (-1: the data are the
//! last bytes of the file). Keys are matched case-insensitively. `ElementDataFile = LIST` and
//! file-pattern forms are not supported.

use std::collections::HashMap;
use std::path::Path;

use super::{
    format_err, open_data, parse_numbers, resolve_data_file, unsupported, ByteOrder, Compression,
    HeaderLines, Skip, StreamSource,
};
use crate::error::{excerpt, InputError};
use crate::source::VolumeMeta;
use crate::voxel::VoxelType;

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
pub fn open_metaimage(path: &Path) -> Result<StreamSource, InputError> {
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
    if ndims != 3 && ndims != 4 {
        return Err(bad(format!(
            "NDims = {ndims}: only 3-D volumes are supported"
        )));
    }
    let sizes: Vec<u64> = parse_numbers(path, "DimSize", require("DimSize")?, ndims)?;
    if ndims == 4 && sizes[3] != 1 {
        return Err(unsupported(
            path,
            format!("4-D MetaImage with DimSize {sizes:?} (only a last size of 1)"),
        ));
    }
    let dims = [sizes[0], sizes[1], sizes[2]];

    let et = require("ElementType")?;
    let ty = match et.to_ascii_uppercase().as_str() {
        "MET_UCHAR" => VoxelType::U8,
        "MET_USHORT" => VoxelType::U16,
        "MET_SHORT" => VoxelType::I16,
        "MET_FLOAT" => VoxelType::F32,
        "MET_CHAR" | "MET_INT" | "MET_UINT" | "MET_LONG" | "MET_ULONG" | "MET_LONG_LONG"
        | "MET_ULONG_LONG" | "MET_DOUBLE" | "MET_UCHAR_ARRAY" | "MET_USHORT_ARRAY"
        | "MET_SHORT_ARRAY" | "MET_FLOAT_ARRAY" | "MET_CHAR_ARRAY" | "MET_INT_ARRAY"
        | "MET_UINT_ARRAY" | "MET_DOUBLE_ARRAY" => {
            return Err(unsupported(
                path,
                format!(
                    "ElementType {et} (supported: MET_UCHAR, MET_USHORT, MET_SHORT, MET_FLOAT)"
                ),
            ))
        }
        _ => return Err(bad(format!("unknown ElementType `{}`", excerpt(et)))),
    };

    let three = |key: &str| -> Result<Option<[f64; 3]>, InputError> {
        match get(key) {
            None => Ok(None),
            Some(v) => {
                let n: Vec<f64> = parse_numbers(path, key, v, ndims)?;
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
    let meta = VolumeMeta {
        dims,
        voxel_type: ty,
        spacing,
        origin,
    };
    open_data(path, &data, start + before, skip, compression, meta, order)
}
