//! Volume sources: anything that yields a volume's z-slices in order, for the streaming writer.

use crate::error::InputError;
use crate::voxel::VoxelType;

/// What a source knows about its volume before reading voxels.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeMeta {
    pub dims: [u64; 3],
    pub voxel_type: VoxelType,
    pub spacing: [f64; 3],
    pub origin: [f64; 3],
}

impl VolumeMeta {
    /// Bytes in one z-slice.
    pub fn slice_bytes(&self) -> usize {
        (self.dims[0] * self.dims[1]) as usize * self.voxel_type.size()
    }
}

/// A volume read slice by slice, z = 0, 1, …, nz−1, each slice `nx·ny` voxels, x fastest,
/// delivered as little-endian bytes of `meta().voxel_type` (sources convert byte order).
pub trait VolumeSource {
    fn meta(&self) -> &VolumeMeta;
    /// Fills `buf` (exactly `meta().slice_bytes()` long) with the next slice.
    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError>;
    /// What the reader noted for the user (a rotation it did not apply, files it ignored),
    /// one line each; the caller prints them, the library prints nothing.
    fn notes(&self) -> &[String] {
        &[]
    }
}

impl<T: VolumeSource + ?Sized> VolumeSource for Box<T> {
    fn meta(&self) -> &VolumeMeta {
        (**self).meta()
    }
    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        (**self).read_slice(buf)
    }
    fn notes(&self) -> &[String] {
        (**self).notes()
    }
}

/// A volume held in memory as little-endian bytes (tests, small generated volumes).
pub struct MemSource {
    meta: VolumeMeta,
    bytes: Vec<u8>,
    next: usize,
}

impl MemSource {
    /// `bytes` must hold `nx·ny·nz` little-endian voxels.
    pub fn new(meta: VolumeMeta, bytes: Vec<u8>) -> MemSource {
        assert_eq!(
            bytes.len() as u64,
            meta.dims.iter().product::<u64>() * meta.voxel_type.size() as u64,
            "MemSource: byte count does not match dims"
        );
        MemSource {
            meta,
            bytes,
            next: 0,
        }
    }
}

impl VolumeSource for MemSource {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }
    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let n = self.meta.slice_bytes();
        buf.copy_from_slice(&self.bytes[self.next..self.next + n]);
        self.next += n;
        Ok(())
    }
}
