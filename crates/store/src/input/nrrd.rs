//! NRRD input: `.nrrd` (attached header, data after the blank line that ends it) and `.nhdr`
//! (detached header, `data file:` relative to the header's directory).
//!
//! Supported: `dimension` 3, 2 (one slice), or 4 with a size-1 first or last axis or time last
//! (`--time T` picks one volume; a first axis of more than one value, vector components, is
//! refused until stores hold channels), every integer `type` of 8 to 64 bits, `float` and
//! `double` (converted by the rule of [`crate::sample`]), `endian`, `encoding` raw, gzip,
//! bzip2 and ascii, `spacings` or `space directions` (vector norms; a rotated or sheared
//! frame is not applied — the volume is converted in its index frame, with a note),
//! `space origin`, `byte skip` and `line skip`. Field names are matched case-insensitively;
//! `key:=value` pairs and comments are ignored.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::{
    format_err, io_err, resolve_data_file, rotation_note, unsupported, ByteOrder, Compression,
    DataLayout, HeaderLines, HeaderOptions, HeaderSource, Skip,
};
use crate::converted::SampleMeta;
use crate::error::{excerpt, InputError};
use crate::sample::{SampleType, Scaling};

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

fn sample_type(path: &Path, name: &str) -> Result<SampleType, InputError> {
    let n = name
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_ascii_lowercase();
    Ok(match n.as_str() {
        "signed char" | "int8" | "int8_t" => SampleType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => SampleType::U8,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            SampleType::U16
        }
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            SampleType::I16
        }
        "int" | "signed int" | "int32" | "int32_t" => SampleType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => SampleType::U32,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t" => SampleType::I64,
        "ulonglong" | "unsigned long long" | "unsigned long long int" | "uint64" | "uint64_t" => {
            SampleType::U64
        }
        "float" => SampleType::F32,
        "double" => SampleType::F64,
        "block" => {
            return Err(unsupported(
                path,
                "NRRD type `block` (opaque bytes, not numbers)",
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
pub fn open_nrrd(path: &Path, opts: &HeaderOptions) -> Result<HeaderSource, InputError> {
    let (f, data_start) = read_header(path)?;
    let bad = |what: String| format_err(path, what);

    let dim: usize = f.require("dimension")?.parse().map_err(|_| {
        bad(format!(
            "`dimension: {}` is not a number",
            excerpt(f.get("dimension").unwrap_or(""))
        ))
    })?;
    if !(2..=4).contains(&dim) {
        return Err(bad(format!(
            "dimension {dim}: only 2-D images, 3-D volumes and 4-D time series are supported"
        )));
    }
    let sizes: Vec<u64> = super::parse_numbers(path, "sizes", f.require("sizes")?, dim)?;
    let ty = sample_type(path, f.require("type")?)?;

    // Per-axis spacing (None: unknown, defaults to 1).
    let mut spacing: Vec<Option<f64>> = vec![None; dim];
    let mut notes = Vec::new();
    if let Some(v) = f.get("space directions") {
        let dirs = vectors(path, "space directions", v)?;
        if dirs.len() != dim {
            return Err(bad(format!(
                "`space directions` has {} entries, expected {dim}",
                dirs.len()
            )));
        }
        // brickcast keeps per-axis spacing (the vector norms); a rotation or shear is noted.
        let mut space = Vec::new();
        for (s, d) in spacing.iter_mut().zip(&dirs) {
            let Some(d) = d else { continue };
            let norm = d.iter().map(|c| c * c).sum::<f64>().sqrt();
            let mut v = [0.0; 3];
            for (o, c) in v.iter_mut().zip(d) {
                *o = *c;
            }
            space.push(v);
            *s = Some(norm);
        }
        if space.len() == 2 {
            space.push([0.0, 0.0, 1.0]);
        }
        if let Ok(d) = <[[f64; 3]; 3]>::try_from(space) {
            notes.extend(rotation_note("`space directions`", &d));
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

    // Drop a size-1 leading axis of a 4-D header (same memory layout); a trailing one is
    // time (one volume when its size is 1).
    let (axes, volumes): (Vec<usize>, u64) = if dim == 2 {
        (vec![0, 1], 1)
    } else if dim == 3 {
        (vec![0, 1, 2], 1)
    } else if sizes[0] == 1 {
        (vec![1, 2, 3], 1)
    } else if sizes[3] == 1 || !is_component_kind(f.get("kinds"), 0) {
        (vec![0, 1, 2], sizes[3])
    } else {
        return Err(unsupported(
            path,
            format!(
                "4-D NRRD with sizes {sizes:?}: a first axis of {} components becomes channels \
                 once stores hold channels",
                sizes[0]
            ),
        ));
    };
    // A 2-D image is one slice (third axis of size 1, spacing 1).
    let dims = [0, 1, 2].map(|a| axes.get(a).map_or(1, |&i| sizes[i]));
    let spacing = [0, 1, 2].map(|a| axes.get(a).and_then(|&i| spacing[i]).unwrap_or(1.0));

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

    let ascii = matches!(
        f.require("encoding")?.to_ascii_lowercase().as_str(),
        "ascii" | "text" | "txt"
    );
    let order = if ty.size() > 1 && !ascii {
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
        "bzip2" | "bz2" => Compression::Bzip2,
        "ascii" | "text" | "txt" => Compression::None,
        "hex" | "zrl" => {
            return Err(unsupported(
                path,
                format!(
                    "NRRD encoding `{}` (supported: raw, gzip, bzip2, ascii)",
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
    let meta = SampleMeta {
        dims,
        sample: ty,
        spacing,
        origin,
    };
    if ascii {
        let skip = match skip {
            Skip::Bytes(n) => n,
            Skip::AtEnd => {
                return Err(bad(
                    "`byte skip: -1` is not valid with ascii encoding".into()
                ))
            }
        };
        let open = || -> Result<Box<dyn crate::converted::SampleSource + Send>, InputError> {
            Ok(Box::new(AsciiSource::open(
                &data,
                start + skip,
                meta.clone(),
                volumes,
                opts.time,
            )?))
        };
        return Ok(crate::converted::Converted::open(
            path,
            open,
            Scaling::IDENTITY,
            opts.rounding,
        )?
        .with_notes(notes));
    }
    let layout = DataLayout {
        header: path,
        data: &data,
        offset: start,
        skip,
        compression,
        meta,
        order,
        volumes,
    };
    Ok(layout.open(Scaling::IDENTITY, opts)?.with_notes(notes))
}

/// Whether `kinds` names axis `a` as a component axis (vector, colour, tensor…) rather than
/// space or time.
fn is_component_kind(kinds: Option<&str>, a: usize) -> bool {
    let Some(k) = kinds.and_then(|k| k.split_whitespace().nth(a)) else {
        return true;
    };
    !matches!(
        k.to_ascii_lowercase().as_str(),
        "domain" | "space" | "time" | "none" | "???"
    )
}

/// `encoding: ascii`: whitespace-separated numbers, one per sample, read a slice at a time.
struct AsciiSource {
    path: PathBuf,
    meta: SampleMeta,
    reader: BufReader<File>,
    word: Vec<u8>,
    read: u64,
}

impl AsciiSource {
    fn open(
        path: &Path,
        start: u64,
        meta: SampleMeta,
        volumes: u64,
        time: Option<u64>,
    ) -> Result<AsciiSource, InputError> {
        let t = time.unwrap_or(0);
        if t >= volumes {
            return Err(format_err(
                path,
                format!(
                    "--time {t}: the file holds {volumes} time points (0..{})",
                    volumes - 1
                ),
            ));
        }
        super::stream::check_dims(path, meta.dims, meta.sample)?;
        let (mut file, _) = super::stream::open_file(path)?;
        file.seek(SeekFrom::Start(start)).map_err(io_err(path))?;
        let mut s = AsciiSource {
            path: path.to_path_buf(),
            meta,
            reader: BufReader::new(file),
            word: Vec::new(),
            read: 0,
        };
        let [x, y, z] = s.meta.dims;
        for _ in 0..t * x * y * z {
            s.next_value()?;
        }
        Ok(s)
    }

    /// The next number as text, or an error at the end of the file.
    fn next_value(&mut self) -> Result<f64, InputError> {
        self.word.clear();
        loop {
            let buf = self.reader.fill_buf().map_err(io_err(&self.path))?;
            if buf.is_empty() {
                break;
            }
            let mut used = 0;
            let mut done = false;
            for &b in buf {
                used += 1;
                if b.is_ascii_whitespace() || b == b',' {
                    if !self.word.is_empty() {
                        done = true;
                        break;
                    }
                } else {
                    if self.word.len() >= 64 {
                        return Err(format_err(
                            &self.path,
                            format!("ascii value {} is longer than 64 characters", self.read),
                        ));
                    }
                    self.word.push(b);
                }
            }
            self.reader.consume(used);
            if done {
                break;
            }
        }
        if self.word.is_empty() {
            return Err(format_err(
                &self.path,
                format!("the ascii data ends after {} values", self.read),
            ));
        }
        let text = String::from_utf8_lossy(&self.word);
        let v: f64 = text.parse().map_err(|_| {
            format_err(
                &self.path,
                format!(
                    "ascii value {} (`{}`) is not a number",
                    self.read,
                    excerpt(&text)
                ),
            )
        })?;
        self.read += 1;
        Ok(v)
    }
}

impl crate::converted::SampleSource for AsciiSource {
    fn sample_meta(&self) -> &SampleMeta {
        &self.meta
    }

    fn read_samples(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let t = self.meta.sample;
        for out in buf.chunks_exact_mut(t.size()) {
            let at = self.read;
            let v = self.next_value()?;
            let ok = match t.integer_range() {
                Some((lo, hi)) => v.fract() == 0.0 && v >= lo && v <= hi,
                None => true,
            };
            if !ok {
                return Err(format_err(
                    &self.path,
                    format!("ascii value {at} ({v}) is not a {t}"),
                ));
            }
            match t {
                SampleType::U8 => out[0] = v as u8,
                SampleType::I8 => out[0] = v as i8 as u8,
                SampleType::U16 => out.copy_from_slice(&(v as u16).to_le_bytes()),
                SampleType::I16 => out.copy_from_slice(&(v as i16).to_le_bytes()),
                SampleType::U32 => out.copy_from_slice(&(v as u32).to_le_bytes()),
                SampleType::I32 => out.copy_from_slice(&(v as i32).to_le_bytes()),
                SampleType::U64 => out.copy_from_slice(&(v as u64).to_le_bytes()),
                SampleType::I64 => out.copy_from_slice(&(v as i64).to_le_bytes()),
                SampleType::F32 => out.copy_from_slice(&(v as f32).to_le_bytes()),
                SampleType::F64 => out.copy_from_slice(&v.to_le_bytes()),
            }
        }
        Ok(())
    }
}
