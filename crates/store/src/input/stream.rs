//! A slice stream over the voxel bytes of an input file: plain bytes at an offset, or a gzip or
//! zlib stream, with byte-order conversion to little endian.
//!
//! The voxel data must end exactly where the volume's voxels end: a plain file holds exactly
//! the voxel bytes after its offset, and a compressed stream decompresses to exactly the voxel
//! bytes and is the last thing in the file. After the last slice the stream is read to its end,
//! which is when a decompressor checks the stream's checksum (gzip: CRC-32 and length in each
//! member's trailer; zlib: Adler-32), so a corrupt file is refused instead of converted into
//! wrong voxels.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use bzip2::bufread::MultiBzDecoder;
use flate2::bufread::{GzDecoder, ZlibDecoder};

use super::ByteOrder;
use crate::converted::{SampleMeta, SampleSource};
use crate::error::{GeometryError, InputError};
use crate::grid::MAX_DIM;
use crate::sample::SampleType;

/// How the voxel bytes after the offset are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Encoding {
    Plain,
    /// One or more gzip members (RFC 1952), each checked against its CRC-32 and length.
    Gzip,
    /// One zlib stream (RFC 1950), checked against its Adler-32.
    Zlib,
    /// One or more bzip2 streams (`bzip2`, NRRD `encoding: bzip2`), each checked against its
    /// CRC.
    Bzip2,
}

/// Streams a volume's voxels, slice by slice, from a file.
pub struct StreamSource {
    path: PathBuf,
    meta: SampleMeta,
    body: Body,
    order: ByteOrder,
    expected: u64,
    /// Bytes of the stream after the voxels (the later volumes of a 4-D file).
    after: u64,
    consumed: u64,
}

/// Checks dims before any allocation is sized from them.
pub(crate) fn check_dims(path: &Path, dims: [u64; 3], ty: SampleType) -> Result<u64, InputError> {
    let geo = |source| InputError::Geometry {
        path: path.to_path_buf(),
        source,
    };
    let [x, y, z] = dims;
    if x == 0 || y == 0 || z == 0 {
        return Err(geo(GeometryError::ZeroDim(x, y, z)));
    }
    let bytes = x
        .checked_mul(y)
        .and_then(|v| v.checked_mul(z))
        .and_then(|v| v.checked_mul(ty.size() as u64))
        .ok_or_else(|| geo(GeometryError::Overflow(x, y, z)))?;
    if let Some(&d) = dims.iter().find(|&&d| d > MAX_DIM) {
        return Err(geo(GeometryError::TooLarge(d)));
    }
    Ok(bytes)
}

/// Checks spacing (finite and positive).
pub(crate) fn check_spacing(path: &Path, s: [f64; 3]) -> Result<(), InputError> {
    if s.iter().any(|v| !v.is_finite() || *v <= 0.0) {
        return Err(InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::Spacing(s[0], s[1], s[2]),
        });
    }
    Ok(())
}

/// Opens `path` for reading voxel data: it must be a file (not a directory). Returns the file
/// and its length.
pub(crate) fn open_file(path: &Path) -> Result<(File, u64), InputError> {
    let io = super::io_err(path);
    let file = File::open(path).map_err(&io)?;
    let m = file.metadata().map_err(&io)?;
    if m.is_dir() {
        return Err(super::format_err(path, "is a directory, not a volume file"));
    }
    Ok((file, m.len()))
}

/// The decoded byte stream of the voxels.
enum Body {
    Plain(BufReader<File>),
    Gzip(GzMembers),
    Zlib(ZlibDecoder<BufReader<File>>),
    Bzip2(MultiBzDecoder<BufReader<File>>),
}

/// Gzip members one after another (as `gzip` and `pigz` write them), each checked against its
/// trailer; bytes after the last member that do not start another member are an error.
struct GzMembers {
    /// `None` only while moving to the next member.
    dec: Option<GzDecoder<BufReader<File>>>,
    file_len: u64,
}

/// An error of the compressed stream, with its own message (the caller adds file and position).
fn data_err(what: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, what)
}

/// Bytes of `r`'s file after its current position.
fn left_in(r: &mut BufReader<File>, file_len: u64) -> u64 {
    r.stream_position()
        .map_or(0, |p| file_len.saturating_sub(p))
}

impl Read for GzMembers {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            let dec = self.dec.as_mut().expect("a gzip member decoder");
            let n = dec.read(buf).map_err(|e| match e.kind() {
                // flate2 reports a member whose header or trailer is cut short as a bare
                // UnexpectedEof (a cut deflate stream has its own message).
                io::ErrorKind::UnexpectedEof if e.get_ref().is_none() => data_err(
                    "the gzip data ends within a member's header or its CRC-32/length trailer"
                        .into(),
                ),
                _ => e,
            })?;
            if n > 0 || buf.is_empty() {
                return Ok(n);
            }
            // A member ended and its trailer matched. More bytes must be another member.
            let inner = dec.get_mut();
            let rest = inner.fill_buf()?;
            if rest.is_empty() {
                return Ok(0);
            }
            if !rest.starts_with(&[0x1f, 0x8b]) {
                let left = left_in(inner, self.file_len);
                return Err(data_err(format!(
                    "{left} bytes after the end of the gzip data are not another gzip member"
                )));
            }
            let inner = self.dec.take().expect("a gzip member decoder").into_inner();
            self.dec = Some(GzDecoder::new(inner));
        }
    }
}

impl Body {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            Body::Plain(r) => r.read(buf),
            Body::Gzip(r) => r.read(buf),
            Body::Zlib(r) => r.read(buf),
            Body::Bzip2(r) => r.read(buf),
        }
    }

    /// Reads `n` bytes and drops them; returns how many there were (fewer at end of stream).
    fn skip(&mut self, n: u64) -> io::Result<u64> {
        let mut buf = [0u8; 8192];
        let mut done = 0;
        while done < n {
            let want = (n - done).min(buf.len() as u64) as usize;
            match self.read(&mut buf[..want]) {
                Ok(0) => break,
                Ok(k) => done += k as u64,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(done)
    }
}

impl StreamSource {
    /// Streams the voxels of `meta` from `path`: with `Plain` encoding the file holds exactly
    /// `offset` bytes then the voxels; compressed, the bytes from `offset` to the end of the
    /// file are the stream, which decompresses to `skip` bytes then exactly the voxels.
    pub(crate) fn open(
        path: &Path,
        offset: u64,
        encoding: Encoding,
        skip: u64,
        meta: SampleMeta,
        order: ByteOrder,
    ) -> Result<StreamSource, InputError> {
        Self::open_part(path, offset, encoding, skip, 0, meta, order)
    }

    /// [`StreamSource::open`] for one volume of several: `skip` bytes of the (decoded) stream
    /// before the voxels and exactly `after` bytes after them. With `Plain` encoding the
    /// voxels start at `offset + skip`.
    pub(crate) fn open_part(
        path: &Path,
        offset: u64,
        encoding: Encoding,
        skip: u64,
        after: u64,
        meta: SampleMeta,
        order: ByteOrder,
    ) -> Result<StreamSource, InputError> {
        let voxels = check_dims(path, meta.dims, meta.sample)?;
        check_spacing(path, meta.spacing)?;
        let io = super::io_err(path);
        let (mut file, len) = open_file(path)?;
        let (offset, skip) = match encoding {
            Encoding::Plain => (
                offset
                    .checked_add(skip)
                    .ok_or_else(|| super::format_err(path, "data offset overflows"))?,
                0,
            ),
            _ => (offset, skip),
        };
        let expected = voxels
            .checked_add(after)
            .ok_or_else(|| super::format_err(path, "data size overflows"))?;
        let have = len.saturating_sub(offset);
        if encoding == Encoding::Plain && have != expected {
            let [x, y, z] = meta.dims;
            let ty = meta.sample;
            return Err(if have < expected {
                InputError::Truncated {
                    path: path.to_path_buf(),
                    expected,
                    found: have,
                }
            } else {
                InputError::Format {
                    path: path.to_path_buf(),
                    what: format!(
                        "holds {have} bytes of voxel data but {x}x{y}x{z} {ty} needs {expected} \
                         ({} bytes too many)",
                        have - expected
                    ),
                }
            });
        }
        if encoding != Encoding::Plain && have == 0 {
            return Err(InputError::Truncated {
                path: path.to_path_buf(),
                expected,
                found: 0,
            });
        }
        file.seek(SeekFrom::Start(offset)).map_err(&io)?;
        let mut buffered = BufReader::with_capacity(1 << 20, file);
        // MetaImage writers have used both zlib and gzip for `CompressedData`: tell them apart
        // by the gzip magic.
        let encoding = match encoding {
            Encoding::Zlib if buffered.fill_buf().map_err(&io)?.starts_with(&[0x1f, 0x8b]) => {
                Encoding::Gzip
            }
            e => e,
        };
        let body = match encoding {
            Encoding::Plain => Body::Plain(buffered),
            Encoding::Gzip => Body::Gzip(GzMembers {
                dec: Some(GzDecoder::new(buffered)),
                file_len: len,
            }),
            Encoding::Zlib => Body::Zlib(ZlibDecoder::new(buffered)),
            Encoding::Bzip2 => Body::Bzip2(MultiBzDecoder::new(buffered)),
        };
        let mut s = StreamSource {
            path: path.to_path_buf(),
            meta,
            body,
            order,
            expected: voxels,
            after,
            consumed: 0,
        };
        if skip > 0 {
            let skipped = s.body.skip(skip).map_err(|e| s.stream_err(0, e))?;
            if skipped < skip {
                return Err(super::format_err(
                    path,
                    format!(
                        "the decompressed data ends after {skipped} bytes, within the \
                         {skip}-byte skip before the voxels"
                    ),
                ));
            }
        }
        Ok(s)
    }

    /// The error for a failed read of the stream at voxel byte `at`.
    fn stream_err(&self, at: u64, e: io::Error) -> InputError {
        if matches!(
            e.kind(),
            io::ErrorKind::UnexpectedEof | io::ErrorKind::InvalidInput | io::ErrorKind::InvalidData
        ) {
            // Decompressors report a cut or damaged stream this way.
            InputError::Format {
                path: self.path.clone(),
                what: format!(
                    "voxel data truncated or corrupt at byte {at} of {} ({e})",
                    self.expected
                ),
            }
        } else {
            InputError::Io {
                path: self.path.clone(),
                source: e,
            }
        }
    }

    /// After the last voxel: the stream must end here, and reading its end checks the
    /// compressed stream's checksum.
    fn finish(&mut self) -> Result<(), InputError> {
        if self.after > 0 {
            let skipped = self
                .body
                .skip(self.after)
                .map_err(|e| self.stream_err(self.expected, e))?;
            if skipped < self.after {
                return Err(InputError::Truncated {
                    path: self.path.clone(),
                    expected: self.expected + self.after,
                    found: self.expected + skipped,
                });
            }
        }
        let mut probe = [0u8; 1];
        let n = loop {
            match self.body.read(&mut probe) {
                Ok(n) => break n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.stream_err(self.expected, e)),
            }
        };
        let [x, y, z] = self.meta.dims;
        let ty = self.meta.sample;
        if n > 0 {
            return Err(super::format_err(
                &self.path,
                match self.body {
                    Body::Plain(_) => format!(
                        "holds more voxel data than the {} bytes {x}x{y}x{z} {ty} needs",
                        self.expected
                    ),
                    _ => format!(
                        "the data decompresses to more than the {} bytes {x}x{y}x{z} {ty} needs",
                        self.expected
                    ),
                },
            ));
        }
        if let Body::Zlib(dec) = &mut self.body {
            let file_len = match dec.get_ref().get_ref().metadata() {
                Ok(m) => m.len(),
                Err(e) => return Err(self.stream_err(self.expected, e)),
            };
            let inner = dec.get_mut();
            let more = inner.fill_buf().map(|b| !b.is_empty());
            match more {
                Ok(false) => {}
                Ok(true) => {
                    let left = left_in(inner, file_len);
                    return Err(super::format_err(
                        &self.path,
                        format!("{left} bytes after the end of the zlib data"),
                    ));
                }
                Err(e) => return Err(self.stream_err(self.expected, e)),
            }
        }
        Ok(())
    }
}

impl SampleSource for StreamSource {
    fn sample_meta(&self) -> &SampleMeta {
        &self.meta
    }

    fn read_samples(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let mut filled = 0;
        while filled < buf.len() {
            match self.body.read(&mut buf[filled..]) {
                Ok(0) => {
                    return Err(InputError::Truncated {
                        path: self.path.clone(),
                        expected: self.expected,
                        found: self.consumed + filled as u64,
                    })
                }
                Ok(n) => filled += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.stream_err(self.consumed + filled as u64, e)),
            }
        }
        self.consumed += filled as u64;
        if self.consumed == self.expected {
            self.finish()?;
        }
        let s = self.meta.sample.size();
        if self.order == ByteOrder::Big && s > 1 {
            for c in buf.chunks_exact_mut(s) {
                c.reverse();
            }
        }
        Ok(())
    }
}
