//! NRRD input: `.nrrd` (attached header, data after the blank line that ends it) and `.nhdr`
//! (detached header, `data file:` relative to the header's directory).
//!
//! Supported: `dimension` 3 (or 4 with a size-1 first or last axis), `type` uchar / ushort /
//! short / float and their aliases, `endian`, `encoding` raw and gzip, `spacings` or
//! `space directions` (vector norms; each vector along a different coordinate axis, else the
//! file is refused: brickcast renders the index frame and cannot rotate or shear),
//! `space origin`, `byte skip` and `line skip`. Field names are matched case-insensitively;
//! `key:=value` pairs and comments are ignored.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::{
    format_err, io_err, open_data, resolve_data_file, unsupported, ByteOrder, Compression,
    HeaderLines, Skip,
};
use crate::error::{excerpt, InputError, Num};
use crate::source::VolumeMeta;
use crate::voxel::VoxelType;

/// A `space directions` vector is along a coordinate axis when its other components are at
/// most this fraction of its largest one (writers leave rounding noise such as 1e-17).
const AXIS_TOLERANCE: f64 = 1e-6;

/// The parsed header: field name (lower case, single spaces) → value.
struct Fields {
    path: PathBuf,
    map: HashMap<String, String>,
}

impl Fields {
    fn get(&self, key: &str) -> Option<&str> {
        self.map.get(key).map(|s| s.as_str())
    }

    fn require(&self, key: &str) -> Result<&str, InputError> {
        self.get(key)
            .ok_or_else(|| format_err(&self.path, format!("NRRD header has no `{key}` field")))
    }
}

fn voxel_type(path: &Path, name: &str) -> Result<VoxelType, InputError> {
    let n = name
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_ascii_lowercase();
    Ok(match n.as_str() {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => VoxelType::U8,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            VoxelType::U16
        }
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            VoxelType::I16
        }
        "float" => VoxelType::F32,
        "signed char"
        | "int8"
        | "int8_t"
        | "int"
        | "signed int"
        | "int32"
        | "int32_t"
        | "uint"
        | "unsigned int"
        | "uint32"
        | "uint32_t"
        | "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t"
        | "ulonglong"
        | "unsigned long long"
        | "unsigned long long int"
        | "uint64"
        | "uint64_t"
        | "double"
        | "block" => {
            return Err(unsupported(
                path,
                format!(
                    "NRRD type `{}` (supported: uchar, ushort, short, float)",
                    excerpt(name)
                ),
            ))
        }
        _ => {
            return Err(format_err(
                path,
                format!("unknown NRRD type `{}`", excerpt(name)),
            ))
        }
    })
}

/// Parses `(a,b,c)` vectors and `none` entries of `space directions` / `space origin`.
fn vectors(path: &Path, key: &str, value: &str) -> Result<Vec<Option<Vec<f64>>>, InputError> {
    let bad = |why: &str| format_err(path, format!("`{key}: {}`: {why}", excerpt(value)));
    let mut out = Vec::new();
    let mut rest = value.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix('(') {
            let end = r.find(')').ok_or_else(|| bad("unclosed `(`"))?;
            let v = r[..end]
                .split(',')
                .map(|c| {
                    c.trim()
                        .parse::<f64>()
                        .map_err(|_| bad(&format!("`{}` is not a number", excerpt(c.trim()))))
                })
                .collect::<Result<Vec<f64>, _>>()?;
            out.push(Some(v));
            rest = r[end + 1..].trim_start();
        } else if rest
            .get(..4)
            .is_some_and(|w| w.eq_ignore_ascii_case("none"))
        {
            out.push(None);
            rest = rest[4..].trim_start();
        } else {
            return Err(bad("expected `(x,y,z)` vectors or `none`"));
        }
    }
    Ok(out)
}

fn read_header(path: &Path) -> Result<(Fields, Option<u64>), InputError> {
    let mut lines = HeaderLines::open(path)?;
    // A header too long for a line is a binary file, not a NRRD.
    let magic = match lines.next_line() {
        Ok(l) => l.unwrap_or_default(),
        Err(InputError::Format { .. }) => String::new(),
        Err(e) => return Err(e),
    };
    if !(magic.starts_with("NRRD")
        && magic.len() == 8
        && magic[4..].bytes().all(|b| b.is_ascii_digit()))
    {
        return Err(format_err(
            path,
            "not a NRRD file (the first line is not `NRRD000x`)",
        ));
    }
    let mut map = HashMap::new();
    // Offset just past the blank line that ends an attached header.
    let mut data_start = None;
    while let Some(line) = lines.next_line()? {
        if line.is_empty() {
            data_start = Some(lines.pos());
            break;
        }
        if line.starts_with('#') {
            continue;
        }
        let Some(colon) = line.find(':') else {
            return Err(format_err(
                path,
                format!("malformed NRRD header line `{}`", excerpt(&line)),
            ));
        };
        if line[colon + 1..].starts_with('=') {
            continue; // key:=value pair
        }
        let key = line[..colon]
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
            .to_ascii_lowercase();
        let key = if key == "datafile" {
            "data file".to_string()
        } else {
            key
        };
        let value = line[colon + 1..].trim().to_string();
        // `data file: LIST` is followed by file names up to the end of the header.
        let list = key == "data file"
            && value
                .split_whitespace()
                .next()
                .is_some_and(|t| t.eq_ignore_ascii_case("list"));
        if map.insert(key.clone(), value).is_some() {
            return Err(format_err(
                path,
                format!("NRRD field `{}` appears twice", excerpt(&key)),
            ));
        }
        if list {
            break;
        }
    }
    Ok((
        Fields {
            path: path.to_path_buf(),
            map,
        },
        data_start,
    ))
}

/// Offset after `n` more lines of `path`, starting at byte `start`.
fn skip_lines(path: &Path, start: u64, n: u64) -> Result<u64, InputError> {
    let io = io_err(path);
    let mut f = File::open(path).map_err(&io)?;
    f.seek(SeekFrom::Start(start)).map_err(&io)?;
    let mut r = BufReader::new(f);
    let mut pos = start;
    let mut buf = Vec::new();
    for i in 0..n {
        buf.clear();
        let got = r.read_until(b'\n', &mut buf).map_err(&io)?;
        if got == 0 || buf.last() != Some(&b'\n') {
            return Err(format_err(
                path,
                format!("file ends within the {n} lines to skip (after {i})"),
            ));
        }
        pos += got as u64;
    }
    Ok(pos)
}

/// Opens a NRRD volume (`.nrrd` or `.nhdr`) as a slice stream.
pub fn open_nrrd(path: &Path) -> Result<super::StreamSource, InputError> {
    let (f, data_start) = read_header(path)?;
    let bad = |what: String| format_err(path, what);

    let dim: usize = f.require("dimension")?.parse().map_err(|_| {
        bad(format!(
            "`dimension: {}` is not a number",
            excerpt(f.get("dimension").unwrap_or(""))
        ))
    })?;
    if dim != 3 && dim != 4 {
        return Err(bad(format!(
            "dimension {dim}: only 3-D volumes are supported"
        )));
    }
    let sizes: Vec<u64> = super::parse_numbers(path, "sizes", f.require("sizes")?, dim)?;
    let ty = voxel_type(path, f.require("type")?)?;

    // Per-axis spacing (None: unknown, defaults to 1).
    let mut spacing: Vec<Option<f64>> = vec![None; dim];
    if let Some(v) = f.get("space directions") {
        let dirs = vectors(path, "space directions", v)?;
        if dirs.len() != dim {
            return Err(bad(format!(
                "`space directions` has {} entries, expected {dim}",
                dirs.len()
            )));
        }
        // Each direction must lie along one coordinate axis, a different one for each data
        // axis: brickcast keeps per-axis spacing and cannot represent a rotation or shear.
        let mut world_axis: Vec<Option<usize>> = Vec::new();
        for (a, (s, d)) in spacing.iter_mut().zip(&dirs).enumerate() {
            let Some(d) = d else {
                world_axis.push(None);
                continue;
            };
            let norm = d.iter().map(|c| c * c).sum::<f64>().sqrt();
            let largest = d.iter().fold(0.0f64, |m, c| m.max(c.abs()));
            let along: Vec<usize> = (0..d.len())
                .filter(|&i| d[i].abs() > AXIS_TOLERANCE * largest)
                .collect();
            let text = || {
                let c: Vec<String> = d.iter().map(|&c| Num(c).to_string()).collect();
                format!("({})", c.join(","))
            };
            if largest.is_finite() && largest > 0.0 && along.len() != 1 {
                return Err(unsupported(
                    path,
                    format!(
                        "`space directions`: axis {a} points along {}, not along a coordinate \
                         axis; brickcast needs axis-aligned data (resample the volume first)",
                        excerpt(&text())
                    ),
                ));
            }
            let w = along.first().copied();
            if let Some(b) = w.and_then(|w| world_axis.iter().position(|x| *x == Some(w))) {
                return Err(unsupported(
                    path,
                    format!(
                        "`space directions`: axes {b} and {a} both point along space axis {}; \
                         brickcast needs axis-aligned data",
                        w.unwrap_or_default()
                    ),
                ));
            }
            world_axis.push(w);
            *s = Some(norm);
        }
    } else if let Some(v) = f.get("spacings") {
        let parts: Vec<&str> = v.split_whitespace().collect();
        if parts.len() != dim {
            return Err(bad(format!(
                "`spacings` has {} values (`{}`), expected {dim}",
                parts.len(),
                excerpt(v)
            )));
        }
        for (s, p) in spacing.iter_mut().zip(parts) {
            let x: f64 = p
                .parse()
                .map_err(|_| bad(format!("`spacings`: `{}` is not a number", excerpt(p))))?;
            *s = if x.is_nan() { None } else { Some(x.abs()) };
        }
    }

    // Drop a size-1 leading or trailing axis of a 4-D header (same memory layout).
    let axes: Vec<usize> = if dim == 3 {
        vec![0, 1, 2]
    } else if sizes[0] == 1 {
        vec![1, 2, 3]
    } else if sizes[3] == 1 {
        vec![0, 1, 2]
    } else {
        return Err(unsupported(
            path,
            format!(
                "4-D NRRD with sizes {sizes:?} (only a size-1 first or last axis can be dropped)"
            ),
        ));
    };
    let dims = [sizes[axes[0]], sizes[axes[1]], sizes[axes[2]]];
    let spacing = [0, 1, 2].map(|a| spacing[axes[a]].unwrap_or(1.0));

    let mut origin = [0.0; 3];
    if let Some(v) = f.get("space origin") {
        match vectors(path, "space origin", v)?.as_slice() {
            [Some(o)] if (1..=3).contains(&o.len()) => origin[..o.len()].copy_from_slice(o),
            _ => {
                return Err(bad(format!(
                    "`space origin: {}` must be one vector of 1 to 3 numbers",
                    excerpt(v)
                )))
            }
        }
    }

    let order = if ty.size() > 1 {
        match f.get("endian").map(|e| e.to_ascii_lowercase()) {
            Some(e) if e == "little" => ByteOrder::Little,
            Some(e) if e == "big" => ByteOrder::Big,
            Some(e) => {
                return Err(bad(format!(
                    "unknown `endian: {}` (expected little or big)",
                    excerpt(&e)
                )))
            }
            None => {
                return Err(bad(format!(
                    "NRRD header has no `endian` field (needed for type {ty})"
                )))
            }
        }
    } else {
        ByteOrder::Little
    };

    let encoding = f.require("encoding")?;
    let compression = match encoding.to_ascii_lowercase().as_str() {
        "raw" => Compression::None,
        "gzip" | "gz" => Compression::Gzip,
        "ascii" | "text" | "txt" | "hex" | "bzip2" | "bz2" | "zrl" => {
            return Err(unsupported(
                path,
                format!(
                    "NRRD encoding `{}` (supported: raw, gzip)",
                    excerpt(encoding)
                ),
            ))
        }
        _ => {
            return Err(bad(format!(
                "unknown NRRD encoding `{}`",
                excerpt(encoding)
            )))
        }
    };

    let line_skip: u64 = match f.get("line skip") {
        None => 0,
        Some(v) => v.parse().map_err(|_| {
            bad(format!(
                "`line skip: {}` must be a non-negative integer",
                excerpt(v)
            ))
        })?,
    };
    let skip = match f.get("byte skip") {
        None => Skip::Bytes(0),
        Some(v) => match v.parse::<i64>() {
            Ok(-1) if compression == Compression::None => Skip::AtEnd,
            Ok(-1) => {
                return Err(bad(format!(
                    "`byte skip: -1` is only valid with raw encoding, not {encoding}"
                )))
            }
            Ok(n) if n >= 0 => Skip::Bytes(n as u64),
            _ => {
                return Err(bad(format!(
                    "`byte skip: {}` must be -1 or a non-negative integer",
                    excerpt(v)
                )))
            }
        },
    };

    let (data, start) = match f.get("data file") {
        Some(name) => {
            let toks: Vec<&str> = name.split_whitespace().collect();
            if toks.first().is_some_and(|t| t.eq_ignore_ascii_case("list"))
                || (toks.len() >= 4 && toks[0].contains('%'))
            {
                return Err(unsupported(
                    path,
                    format!(
                        "multi-file NRRD data (`data file: {}`); only a single data file is supported",
                        excerpt(name)
                    ),
                ));
            }
            (resolve_data_file(path, name)?, 0)
        }
        None => match data_start {
            Some(s) => (path.to_path_buf(), s),
            None => {
                return Err(bad(
                    "NRRD header has no `data file` field and no blank line ending it (no attached data)".into(),
                ))
            }
        },
    };
    let start = if line_skip > 0 {
        skip_lines(&data, start, line_skip)?
    } else {
        start
    };
    let meta = VolumeMeta {
        dims,
        voxel_type: ty,
        spacing,
        origin,
    };
    open_data(path, &data, start, skip, compression, meta, order)
}
