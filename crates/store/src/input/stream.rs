//! A slice stream over bytes from any reader: a file at an offset, optionally gzip-compressed,
//! with byte-order conversion to little endian.

use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use flate2::read::MultiGzDecoder;

use super::ByteOrder;
use crate::error::{GeometryError, InputError};
use crate::grid::MAX_DIM;
use crate::source::{VolumeMeta, VolumeSource};
use crate::voxel::VoxelType;

/// Streams a volume's voxels, slice by slice, from a reader.
pub struct StreamSource {
    path: PathBuf,
    meta: VolumeMeta,
    reader: Box<dyn Read + Send>,
    order: ByteOrder,
    expected: u64,
    consumed: u64,
}

/// Checks dims before any allocation is sized from them.
pub(crate) fn check_dims(path: &Path, dims: [u64; 3], ty: VoxelType) -> Result<u64, InputError> {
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

impl StreamSource {
    /// Opens `path`, skips `offset` bytes and streams `dims` voxels of `ty`. With `gzip` the
    /// bytes after `offset` are a gzip stream. With `exact_size` (raw and uncompressed data
    /// files) the file must hold exactly `offset` plus the voxel bytes.
    #[allow(clippy::too_many_arguments)]
    pub fn from_file(
        path: &Path,
        offset: u64,
        dims: [u64; 3],
        ty: VoxelType,
        spacing: [f64; 3],
        origin: [f64; 3],
        order: ByteOrder,
        gzip: bool,
        exact_size: bool,
    ) -> Result<StreamSource, InputError> {
        let expected = check_dims(path, dims, ty)?;
        if spacing.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(InputError::Geometry {
                path: path.to_path_buf(),
                source: GeometryError::Spacing(spacing[0], spacing[1], spacing[2]),
            });
        }
        let io = |e: io::Error| InputError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        let mut file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        if !gzip {
            let have = len.saturating_sub(offset);
            if have < expected || (exact_size && have != expected) {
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
                            "file holds {have} bytes of voxel data but {}x{}x{} {} needs {expected}",
                            dims[0], dims[1], dims[2], ty
                        ),
                    }
                });
            }
        }
        file.seek(SeekFrom::Start(offset)).map_err(io)?;
        let buffered = BufReader::with_capacity(1 << 20, file);
        let reader: Box<dyn Read + Send> = if gzip {
            Box::new(MultiGzDecoder::new(buffered))
        } else {
            Box::new(buffered)
        };
        Ok(Self::from_reader(
            path, reader, dims, ty, spacing, origin, order,
        ))
    }

    /// Streams from an already positioned reader (dims must have been checked).
    pub fn from_reader(
        path: &Path,
        reader: Box<dyn Read + Send>,
        dims: [u64; 3],
        ty: VoxelType,
        spacing: [f64; 3],
        origin: [f64; 3],
        order: ByteOrder,
    ) -> StreamSource {
        StreamSource {
            path: path.to_path_buf(),
            meta: VolumeMeta {
                dims,
                voxel_type: ty,
                spacing,
                origin,
            },
            reader,
            order,
            expected: dims.iter().product::<u64>() * ty.size() as u64,
            consumed: 0,
        }
    }
}

impl VolumeSource for StreamSource {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let mut filled = 0;
        while filled < buf.len() {
            match self.reader.read(&mut buf[filled..]) {
                Ok(0) => {
                    return Err(InputError::Truncated {
                        path: self.path.clone(),
                        expected: self.expected,
                        found: self.consumed + filled as u64,
                    })
                }
                Ok(n) => filled += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::UnexpectedEof
                            | io::ErrorKind::InvalidInput
                            | io::ErrorKind::InvalidData
                    ) =>
                {
                    // Decompressors report a cut or damaged stream this way.
                    return Err(InputError::Format {
                        path: self.path.clone(),
                        what: format!(
                            "voxel data truncated or corrupt after {} of {} bytes ({e})",
                            self.consumed + filled as u64,
                            self.expected
                        ),
                    });
                }
                Err(e) => {
                    return Err(InputError::Io {
                        path: self.path.clone(),
                        source: e,
                    })
                }
            }
        }
        self.consumed += filled as u64;
        let s = self.meta.voxel_type.size();
        if self.order == ByteOrder::Big && s > 1 {
            for c in buf.chunks_exact_mut(s) {
                c.reverse();
            }
        }
        Ok(())
    }
}
