//! A brick's voxel buffer: owned memory, or a view of a read-only mapping of the store file.

use std::fmt;
use std::ops::Deref;
use std::sync::Arc;

use bytemuck::Pod;

use crate::mapping::Mapping;

/// Voxels of one type, read as a slice: either a `Vec` of their own, or (for an uncompressed
/// brick of a store opened with [`crate::MmapChoice::auto`]) the brick's stored bytes in the
/// file's mapping, viewed in place without a copy.
///
/// A mapped view is checked at construction to be aligned to `T` and a whole number of `T`s,
/// so reading it never fails. When the last clone of a mapped view is dropped, the page-table
/// entries of the pages lying wholly inside it are dropped ([`Mapping`]'s release), so that
/// resident memory follows the bricks in use.
pub struct Voxels<T: Pod>(Repr<T>);

enum Repr<T> {
    Owned(Vec<T>),
    Mapped(Arc<MappedRange>),
}

/// Bytes `start..start + len` of a mapping, released when the last view of them goes.
struct MappedRange {
    map: Arc<Mapping>,
    start: usize,
    len: usize,
}

impl MappedRange {
    fn bytes(&self) -> &[u8] {
        &self.map.bytes()[self.start..self.start + self.len]
    }
}

impl Drop for MappedRange {
    fn drop(&mut self) {
        self.map.release(self.start, self.len);
    }
}

impl<T: Pod> Voxels<T> {
    /// A view of bytes `start..start + len` of `map` as voxels, or `None` when the range lies
    /// outside the mapping, is not a whole number of voxels, or is not aligned to `T` (the
    /// caller then copies). The bytes are taken as native-endian voxels: only little-endian
    /// machines map stores ([`crate::MmapChoice`]).
    pub fn mapped(map: &Arc<Mapping>, start: usize, len: usize) -> Option<Voxels<T>> {
        let bytes = map.bytes().get(start..start.checked_add(len)?)?;
        bytemuck::try_cast_slice::<u8, T>(bytes).ok()?;
        Some(Voxels(Repr::Mapped(Arc::new(MappedRange {
            map: map.clone(),
            start,
            len,
        }))))
    }

    /// Whether these voxels are a view of a mapped file.
    pub fn is_mapped(&self) -> bool {
        matches!(self.0, Repr::Mapped(_))
    }

    /// The owned buffer back (e.g. to decode another brick into it); `None` for a mapped view.
    pub fn into_vec(self) -> Option<Vec<T>> {
        match self.0 {
            Repr::Owned(v) => Some(v),
            Repr::Mapped(_) => None,
        }
    }

    /// The voxels, writable: a mapped view is first copied into a buffer of its own.
    pub fn make_mut(&mut self) -> &mut [T] {
        if let Repr::Mapped(m) = &self.0 {
            let v = bytemuck::cast_slice::<u8, T>(m.bytes()).to_vec();
            self.0 = Repr::Owned(v);
        }
        match &mut self.0 {
            Repr::Owned(v) => v,
            Repr::Mapped(_) => unreachable!("copied just above"),
        }
    }
}

impl<T: Pod> Deref for Voxels<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match &self.0 {
            Repr::Owned(v) => v,
            // Alignment and length were checked by `Voxels::mapped`: this cannot panic.
            Repr::Mapped(m) => bytemuck::cast_slice(m.bytes()),
        }
    }
}

impl<T: Pod> From<Vec<T>> for Voxels<T> {
    fn from(v: Vec<T>) -> Voxels<T> {
        Voxels(Repr::Owned(v))
    }
}

/// Cheap for a mapped view (the clone shares it); a copy for owned voxels.
impl<T: Pod> Clone for Voxels<T> {
    fn clone(&self) -> Voxels<T> {
        Voxels(match &self.0 {
            Repr::Owned(v) => Repr::Owned(v.clone()),
            Repr::Mapped(m) => Repr::Mapped(m.clone()),
        })
    }
}

/// The voxels, as a slice's `Debug` lists them (owned or mapped alike).
impl<T: Pod + fmt::Debug> fmt::Debug for Voxels<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&**self, f)
    }
}

/// By content: a mapped view equals an owned buffer of the same voxels.
impl<T: Pod + PartialEq> PartialEq for Voxels<T> {
    fn eq(&self, other: &Voxels<T>) -> bool {
        **self == **other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owned_voxels_give_their_buffer_back_and_compare_by_content() {
        let v: Voxels<u16> = vec![1, 2, 3].into();
        assert_eq!(&*v, &[1, 2, 3]);
        assert!(!v.is_mapped());
        let mut w = v.clone();
        w.make_mut()[0] = 9;
        assert_ne!(v, w);
        assert_eq!(format!("{w:?}"), "[9, 2, 3]");
        assert_eq!(v.into_vec(), Some(vec![1, 2, 3]));
    }
}
