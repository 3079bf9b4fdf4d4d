//! A brick in memory: its geometry and its typed voxels (core plus halo).

use crate::grid::BrickBox;
use crate::voxel::VoxelType;

/// Typed voxels of one brick, x fastest, then y, then z, over the stored (padded) box.
#[derive(Clone, Debug, PartialEq)]
pub enum BrickData {
    U8(Vec<u8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    F32(Vec<f32>),
}

impl BrickData {
    /// Decodes little-endian bytes into typed voxels.
    pub fn from_le_bytes(ty: VoxelType, bytes: &[u8]) -> BrickData {
        match ty {
            VoxelType::U8 => BrickData::U8(bytes.to_vec()),
            VoxelType::U16 => BrickData::U16(
                bytes
                    .chunks_exact(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]))
                    .collect(),
            ),
            VoxelType::I16 => BrickData::I16(
                bytes
                    .chunks_exact(2)
                    .map(|c| i16::from_le_bytes([c[0], c[1]]))
                    .collect(),
            ),
            VoxelType::F32 => BrickData::F32(
                bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            ),
        }
    }

    pub fn voxel_type(&self) -> VoxelType {
        match self {
            BrickData::U8(_) => VoxelType::U8,
            BrickData::U16(_) => VoxelType::U16,
            BrickData::I16(_) => VoxelType::I16,
            BrickData::F32(_) => VoxelType::F32,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            BrickData::U8(v) => v.len(),
            BrickData::U16(v) => v.len(),
            BrickData::I16(v) => v.len(),
            BrickData::F32(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Voxel `i` as f64.
    pub fn get(&self, i: usize) -> f64 {
        match self {
            BrickData::U8(v) => v[i] as f64,
            BrickData::U16(v) => v[i] as f64,
            BrickData::I16(v) => v[i] as f64,
            BrickData::F32(v) => v[i] as f64,
        }
    }

    /// Bytes of memory the voxels occupy.
    pub fn bytes(&self) -> usize {
        self.len() * self.voxel_type().size()
    }
}

/// One decoded brick.
#[derive(Clone, Debug, PartialEq)]
pub struct Brick {
    /// Linear brick index in the store.
    pub index: u64,
    pub bbox: BrickBox,
    pub halo: u32,
    pub data: BrickData,
}

impl Brick {
    /// The voxel at volume coordinates `v`, which must lie inside the stored box (core ± halo;
    /// coordinates below 0 or past the volume read the replicated edge).
    pub fn voxel(&self, v: [i64; 3]) -> Option<f64> {
        let h = self.halo as i64;
        let mut l = [0usize; 3];
        for a in 0..3 {
            let o = v[a] - (self.bbox.core_origin[a] as i64 - h);
            if o < 0 || o >= self.bbox.padded[a] as i64 {
                return None;
            }
            l[a] = o as usize;
        }
        let p = self.bbox.padded;
        Some(
            self.data
                .get((l[2] * p[1] as usize + l[1]) * p[0] as usize + l[0]),
        )
    }
}
