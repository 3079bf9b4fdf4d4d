//! A [`Store`] over a [`BrickSource`]: the store's accessors describe the source's levels,
//! and its bricks are assembled by the source (module `brick_source`).

use std::sync::Arc;
use std::time::Instant;

use crate::brick::{Brick, BrickData};
use crate::brick_source::{BrickRange, BrickSource, Learned, SourceLayout, SourceStorage};
use crate::error::StoreError;
use crate::grid::BrickGrid;
use crate::header::{
    Header, IndexEntry, FLAG_CONSTANT, FLAG_NO_FINITE, FORMAT_VERSION, SINGLE_CHANNEL_VERSION,
};
use crate::level::LevelInfo;
use crate::read_stages::ReadStages;
use crate::reader::{File, Store};
use crate::storage::Storage;

impl Store<Box<dyn Storage>> {
    /// A store whose bricks `source` assembles on demand, laid out as `layout` says. Fails
    /// when a level's geometry is not valid for the brick size and halo, or when known ranges
    /// do not match the levels' brick counts.
    pub fn from_source(
        layout: SourceLayout,
        source: Arc<dyn BrickSource>,
    ) -> Result<Store<Box<dyn Storage>>, StoreError> {
        let name = layout.name.clone();
        let bad = |what: String| StoreError::BadHeader {
            path: name.clone(),
            what,
        };
        if layout.levels.is_empty() {
            return Err(bad("the image has no levels".into()));
        }
        let ty = layout.voxel_type;
        let channels = layout.channel_ranges.len().max(1);
        if channels > 1 {
            if channels > crate::MAX_CHANNELS as usize {
                return Err(bad(format!(
                    "{channels} channels (at most {})",
                    crate::MAX_CHANNELS
                )));
            }
            if layout.ranges.is_some() {
                return Err(bad("known brick ranges describe one channel".into()));
            }
        }
        let mut levels = Vec::with_capacity(layout.levels.len());
        let mut index = Vec::new();
        let mut planes = Vec::new();
        for (l, lv) in layout.levels.iter().enumerate() {
            let grid = BrickGrid::new(lv.dims, layout.brick, layout.halo)
                .map_err(|e| bad(format!("level {l}: {e}")))?;
            let count = grid.brick_count();
            let known = match &layout.ranges {
                Some(r) => {
                    let r = r
                        .get(l)
                        .ok_or_else(|| bad(format!("level {l}: no brick ranges")))?;
                    if r.len() as u64 != count {
                        return Err(bad(format!(
                            "level {l}: {} brick ranges for {count} bricks",
                            r.len()
                        )));
                    }
                    Some(r)
                }
                None => None,
            };
            let first = index.len() as u64;
            let mut bytes = 0u64;
            for b in 0..count {
                let length = grid.brick_bytes(b, ty);
                bytes += length * channels as u64;
                let (min, max, flags) = match known.map(|r| r[b as usize]) {
                    Some(r) if !r.finite => (0.0, 0.0, FLAG_NO_FINITE),
                    Some(r) if r.min == r.max && ty != crate::VoxelType::F32 => {
                        (r.min, r.max, FLAG_CONSTANT)
                    }
                    Some(r) => (r.min, r.max, 0),
                    None => (f64::NEG_INFINITY, f64::INFINITY, 0),
                };
                let entry = IndexEntry {
                    offset: 0,
                    length,
                    min,
                    max,
                    crc: 0,
                    flags,
                };
                if channels > 1 {
                    // One plane per channel, ranges unknown until read; the brick's entry
                    // is the planes taken together.
                    let at = planes.len();
                    planes.extend(std::iter::repeat_n(entry, channels));
                    index.push(IndexEntry::whole(&planes[at..]));
                } else {
                    index.push(entry);
                }
            }
            levels.push(LevelInfo {
                level: l as u32,
                dims: lv.dims,
                spacing: lv.spacing,
                offset: lv.offset,
                grid,
                first_brick: first,
                brick_count: count,
                bytes,
            });
        }
        let l0 = &layout.levels[0];
        let header = Header {
            version: if channels > 1 {
                FORMAT_VERSION
            } else {
                SINGLE_CHANNEL_VERSION
            },
            dims: l0.dims,
            voxel_type: ty,
            halo: layout.halo,
            brick: layout.brick,
            spacing: l0.spacing,
            origin: layout.origin,
            value_min: layout.value_range[0],
            value_max: layout.value_range[1],
            brick_count: index.len() as u64,
            index_offset: 0,
            data_offset: 0,
            data_bytes: 0,
            index_crc: 0,
            order: 0,
            level_count: levels.len() as u32,
            level_crc: 0,
            channels: channels as u32,
        };
        let learned = Learned::new(index.len());
        let storage: Box<dyn Storage> = Box::new(SourceStorage { name });
        let file = Arc::new(File {
            storage,
            header,
            levels,
            index,
            planes,
            channel_ranges: layout.channel_ranges.iter().map(|r| (r[0], r[1])).collect(),
            file_size: 0,
            source: Some((source, learned)),
        });
        Ok(Store::view(file, 0))
    }
}

impl<S: Storage> Store<S> {
    /// The source the bricks come from, when this store is an image read in place
    /// ([`Store::from_source`]); `None` for a store file.
    pub fn source(&self) -> Option<&Arc<dyn BrickSource>> {
        self.file.source.as_ref().map(|(s, _)| s)
    }

    /// What is known of brick `brick`'s value range before reading it: the index's entry for
    /// a store file (always known), for a source its known range or the one learned when
    /// the brick was last read (`None` when neither).
    pub fn brick_range(&self, brick: u64) -> Option<BrickRange> {
        let e = self.entry(brick);
        if !e.has_finite() {
            return Some(BrickRange {
                min: 0.0,
                max: 0.0,
                finite: false,
            });
        }
        if e.min.is_finite() && e.max.is_finite() {
            return Some(BrickRange {
                min: e.min,
                max: e.max,
                finite: true,
            });
        }
        let (_, learned) = self.file.source.as_ref()?;
        learned.get(self.first + brick as usize)
    }

    /// Brick `brick` assembled by the source into `buf`, its range learned.
    pub(crate) fn source_brick(
        &self,
        brick: u64,
        buf: &mut Vec<u8>,
        spare: Option<BrickData>,
        stages: &mut ReadStages,
    ) -> Result<Brick, StoreError> {
        let (source, learned) = self.file.source.as_ref().expect("a source-backed store");
        let bbox = self.grid.brick_box(brick);
        source.read_brick(self.level, brick, &bbox, buf, stages)?;
        let t = Instant::now();
        let ty = self.header.voxel_type;
        let want = self.decoded_bytes(brick);
        if buf.len() as u64 != want {
            return Err(StoreError::BadIndexEntry {
                path: self.path().to_path_buf(),
                brick,
                level: self.level,
                what: format!("the source gave {} bytes for {want}", buf.len()),
            });
        }
        // A brick whose range is known (an index) needs no pass over its voxels.
        let e = self.entry(brick);
        let range = if !e.has_finite() {
            BrickRange {
                min: 0.0,
                max: 0.0,
                finite: false,
            }
        } else if e.min.is_finite() && e.max.is_finite() {
            BrickRange {
                min: e.min,
                max: e.max,
                finite: true,
            }
        } else {
            let st = ty.stats(buf);
            let r = BrickRange {
                min: st.min,
                max: st.max,
                finite: st.any_finite(),
            };
            learned.set(self.first + brick as usize, r);
            r
        };
        let data = BrickData::from_le_bytes_reusing(ty, buf, spare);
        let b = Brick::with_planes(brick, bbox, self.header.halo, self.channels(), data).map_err(
            |err| StoreError::BadIndexEntry {
                path: self.path().to_path_buf(),
                brick,
                level: self.level,
                what: err.to_string(),
            },
        )?;
        stages.decode += t.elapsed();
        let min = if range.finite {
            range.min
        } else {
            f64::NEG_INFINITY
        };
        Ok(b.with_min(min))
    }
}
