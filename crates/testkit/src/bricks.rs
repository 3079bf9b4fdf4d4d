//! An in-memory [`BrickSource`]: volumes held whole, one per level, assembled into bricks the
//! way the store writer lays them out (x fastest, positions clamped into the level) — what an
//! image read in place looks like to the renderer, without a file format in between.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use brickcast_store::{
    BrickBox, BrickRange, BrickSource, ReadStages, SourceLayout, SourceLevel, Storage, Store,
    StoreError, VoxelType,
};

use crate::volume::RawVolume;

/// One level: its voxels and where they sit.
pub struct MemLevel {
    pub volume: RawVolume,
    pub spacing: [f64; 3],
    pub offset: [f64; 3],
}

/// Levels of voxels in memory as a brick source; counts the bricks it assembled.
pub struct MemBricks {
    levels: Vec<MemLevel>,
    ty: VoxelType,
    /// Bricks assembled so far.
    pub reads: AtomicU64,
}

impl MemBricks {
    /// A source of `levels` (level 0 first, all of one voxel type).
    pub fn new(levels: Vec<MemLevel>) -> MemBricks {
        let ty = levels[0].volume.voxel_type();
        assert!(levels.iter().all(|l| l.volume.voxel_type() == ty));
        MemBricks {
            levels,
            ty,
            reads: AtomicU64::new(0),
        }
    }

    /// The layout of this source with bricks of `brick`³ and `halo`, level 0's range as the
    /// value range, and per-brick ranges when `ranges` is given.
    pub fn layout(
        &self,
        name: &str,
        brick: u32,
        halo: u32,
        value_range: [f64; 2],
        ranges: Option<Vec<Vec<BrickRange>>>,
    ) -> SourceLayout {
        SourceLayout {
            name: PathBuf::from(name),
            voxel_type: self.ty,
            brick,
            halo,
            origin: [0.0; 3],
            value_range,
            levels: self
                .levels
                .iter()
                .map(|l| SourceLevel {
                    dims: l.volume.dims(),
                    spacing: l.spacing,
                    offset: l.offset,
                })
                .collect(),
            ranges,
            channel_ranges: Vec::new(),
        }
    }

    /// A store over `levels` (see [`MemBricks::layout`]).
    pub fn store(
        levels: Vec<MemLevel>,
        brick: u32,
        halo: u32,
        value_range: [f64; 2],
        ranges: Option<Vec<Vec<BrickRange>>>,
    ) -> (Store<Box<dyn Storage>>, Arc<MemBricks>) {
        let src = Arc::new(MemBricks::new(levels));
        let layout = src.layout("in-place", brick, halo, value_range, ranges);
        let store = Store::from_source(layout, src.clone()).expect("a valid layout");
        (store, src)
    }
}

impl BrickSource for MemBricks {
    fn read_brick(
        &self,
        level: u32,
        _brick: u64,
        bbox: &BrickBox,
        out: &mut Vec<u8>,
        _stages: &mut ReadStages,
    ) -> Result<u64, StoreError> {
        self.reads.fetch_add(1, Ordering::Relaxed);
        let lv = &self.levels[level as usize];
        let n = lv.volume.dims();
        let vs = self.ty.size();
        let h = (bbox.padded[0] - bbox.core[0]) / 2;
        let bytes = &lv.volume.bytes;
        out.clear();
        let at = |o: u64, l: u64, n: u64| (o + l).saturating_sub(h).min(n - 1);
        for lz in 0..bbox.padded[2] {
            let z = at(bbox.core_origin[2], lz, n[2]);
            for ly in 0..bbox.padded[1] {
                let y = at(bbox.core_origin[1], ly, n[1]);
                for lx in 0..bbox.padded[0] {
                    let x = at(bbox.core_origin[0], lx, n[0]);
                    let i = (((z * n[1] + y) * n[0] + x) as usize) * vs;
                    out.extend_from_slice(&bytes[i..i + vs]);
                }
            }
        }
        Ok(out.len() as u64)
    }
}
