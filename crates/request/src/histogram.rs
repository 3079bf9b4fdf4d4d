//! The histogram of a store, from a coarse level: what the viewer draws under its range
//! sliders, what `brickcast info` prints, and what the automatic transfer-function range
//! ([`crate::auto_range`]) is computed from.
//!
//! The level counted is the finest with at most [`MAX_VOXELS`] voxels (2²¹: a 1024³ store's
//! level 3; a small store's level 0), else the coarsest; so it is read in milliseconds
//! whatever the store's size. A level with more voxels than that (a large store without
//! coarser levels, `--levels 0`) is sampled: as many of its bricks as hold [`MAX_VOXELS`]
//! core voxels, evenly spaced in brick order, are read.

use brickcast_store::{BrickData, Storage, Store, StoreError, VoxelType};

/// Bins of the display histogram ([`Histogram::display`]).
pub const BINS: usize = 128;

/// Bins of the fine histogram at most.
pub const FINE_BINS: usize = 4096;

/// Voxels counted at most: the level is the finest with at most this many, and a larger
/// level is sampled brick by brick.
pub const MAX_VOXELS: u64 = 1 << 21;

/// A store's histogram: counts of the coarsest level's finite core voxels.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// `[min(0, vmin), vmax]` of the store's header (`lo + 1` as `hi` when the data is
    /// constant): the range of the display bins, and the old default transfer-function range.
    pub range: [f64; 2],
    /// [`BINS`] equal bins over `range` (bin `floor((v − lo)/(hi − lo)·BINS)`, clamped).
    pub display: Vec<u64>,
    /// The fine bins: bin `i` holds the values in `[start + i·width, start + (i+1)·width)`.
    /// Integer data has integer `start` and `width` (one bin per value when the range spans
    /// at most [`FINE_BINS`] values), so a padding value has a bin of its own.
    pub fine: Vec<u64>,
    pub start: f64,
    pub width: f64,
    /// The voxel type of the store.
    pub voxel_type: VoxelType,
    /// The level counted, and the bricks read of that level's bricks.
    pub level: u32,
    pub bricks_read: u64,
    pub bricks: u64,
}

impl Histogram {
    /// Voxels counted.
    pub fn total(&self) -> u64 {
        self.fine.iter().sum()
    }

    /// The lowest value of fine bin `i`.
    pub fn bin_lo(&self, i: usize) -> f64 {
        self.start + i as f64 * self.width
    }

    /// The value a fine bin stands for: its only value for integer bins one value wide,
    /// else its centre.
    pub fn bin_value(&self, i: usize) -> f64 {
        if self.integer() && self.width == 1.0 {
            self.bin_lo(i)
        } else {
            self.bin_lo(i) + 0.5 * self.width
        }
    }

    /// The fine bin holding value `v` (clamped to the bins).
    pub fn bin_of(&self, v: f64) -> usize {
        let t = ((v - self.start) / self.width).floor();
        (t.max(0.0) as usize).min(self.fine.len() - 1)
    }

    /// Whether the voxels are integers.
    pub fn integer(&self) -> bool {
        self.voxel_type != VoxelType::F32
    }

    /// A histogram of `values` (tests, and volumes in memory), as [`store_histogram`] counts.
    pub fn of_values(voxel_type: VoxelType, values: impl IntoIterator<Item = f64> + Clone) -> Self {
        let (mut vmin, mut vmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.clone().into_iter().filter(|v| v.is_finite()) {
            vmin = vmin.min(v);
            vmax = vmax.max(v);
        }
        if vmin > vmax {
            (vmin, vmax) = (0.0, 0.0);
        }
        let mut h = Histogram::empty(voxel_type, vmin, vmax);
        for v in values {
            h.count(v, 1);
        }
        h
    }

    /// No counts yet, for data in `[vmin, vmax]`.
    fn empty(voxel_type: VoxelType, vmin: f64, vmax: f64) -> Histogram {
        let lo = vmin.min(0.0);
        let hi = if vmax > lo { vmax } else { lo + 1.0 };
        let (start, width, n) = if voxel_type == VoxelType::F32 {
            (lo, (hi - lo) / FINE_BINS as f64, FINE_BINS)
        } else {
            // Integer bins: [lo, hi] spans hi − lo + 1 values.
            let span = (hi - lo).round() + 1.0;
            let width = (span / FINE_BINS as f64).ceil().max(1.0);
            (lo.round(), width, (span / width).ceil() as usize)
        };
        Histogram {
            range: [lo, hi],
            display: vec![0; BINS],
            fine: vec![0; n.max(1)],
            start,
            width,
            voxel_type,
            level: 0,
            bricks_read: 0,
            bricks: 0,
        }
    }

    /// Counts `n` voxels of value `v` (non-finite voxels are left out).
    fn count(&mut self, v: f64, n: u64) {
        if !v.is_finite() {
            return;
        }
        let [lo, hi] = self.range;
        let t = ((v - lo) / (hi - lo) * BINS as f64).floor();
        self.display[(t.max(0.0) as usize).min(BINS - 1)] += n;
        let i = self.bin_of(v);
        self.fine[i] += n;
    }
}

/// The histogram of `store`: the finite core voxels of its finest level with at most
/// [`MAX_VOXELS`] voxels (else of its coarsest, sampled brick by brick), in the display bins
/// over the store's `[min(0, vmin), vmax]` and in the fine bins.
pub fn store_histogram<S: Storage>(store: &Store<S>) -> Result<Histogram, StoreError> {
    let h0 = store.header();
    let mut hist = Histogram::empty(h0.voxel_type, h0.value_min, h0.value_max);
    let voxels_of = |d: [u64; 3]| d[0] * d[1] * d[2];
    let levels = store.levels();
    let chosen_level = levels
        .iter()
        .position(|l| voxels_of(l.dims) <= MAX_VOXELS)
        .unwrap_or(levels.len().saturating_sub(1)) as u32;
    let level;
    let s = if chosen_level == 0 {
        store
    } else {
        level = store.level(chosen_level)?;
        &level
    };
    let bricks = s.grid().brick_count();
    let d = s.header().dims;
    let per_brick = (voxels_of(d) / bricks.max(1)).max(1);
    let wanted = (MAX_VOXELS / per_brick).max(1);
    let chosen: Vec<u64> = if bricks <= wanted {
        (0..bricks).collect()
    } else {
        (0..wanted).map(|k| k * bricks / wanted).collect()
    };
    let halo = s.header().halo as u64;
    // Integer voxels are counted per value first (one increment each), then binned.
    let offset = if h0.voxel_type == VoxelType::I16 {
        32768
    } else {
        0
    };
    let mut per_value = vec![0u64; if hist.integer() { 1 << 16 } else { 0 }];
    let mut per_u8 = [[0u64; 256]; 4];
    for &i in &chosen {
        let brick = s.read_brick(i)?;
        let bb = *brick.bbox();
        let data = brick.data();
        let (px, py) = (bb.padded[0], bb.padded[1]);
        for z in 0..bb.core[2] {
            for y in 0..bb.core[1] {
                let row = (((z + halo) * py + (y + halo)) * px + halo) as usize;
                let core = row..row + bb.core[0] as usize;
                match data {
                    BrickData::U8(v) => {
                        // Four tables counted in turn: in runs of one value (air, zeros) each
                        // increment would otherwise wait on the last one's store.
                        let mut row = v[core].chunks_exact(4);
                        for q in &mut row {
                            for (t, &x) in q.iter().enumerate() {
                                per_u8[t][x as usize] += 1;
                            }
                        }
                        row.remainder()
                            .iter()
                            .for_each(|&x| per_u8[0][x as usize] += 1);
                    }
                    BrickData::U16(v) => v[core].iter().for_each(|&x| per_value[x as usize] += 1),
                    BrickData::I16(v) => v[core]
                        .iter()
                        .for_each(|&x| per_value[(x as i32 + offset) as usize] += 1),
                    BrickData::F32(v) => v[core].iter().for_each(|&x| hist.count(x as f64, 1)),
                }
            }
        }
    }
    for (k, c) in per_value.iter_mut().take(256).enumerate() {
        *c += per_u8.iter().map(|t| t[k]).sum::<u64>();
    }
    for (k, &c) in per_value.iter().enumerate() {
        if c > 0 {
            hist.count((k as i64 - offset as i64) as f64, c);
        }
    }
    hist.level = chosen_level;
    hist.bricks_read = chosen.len() as u64;
    hist.bricks = bricks;
    Ok(hist)
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_store::{store_in_memory, Phantom, WriteOptions};

    #[test]
    fn counts_every_voxel_of_a_small_store_once() {
        let store = store_in_memory(
            "p".as_ref(),
            &mut Phantom::new([40, 36, 20], VoxelType::U8, 3),
            WriteOptions {
                brick: 8,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        let h = store_histogram(&store).unwrap();
        // Small enough: level 0.
        assert_eq!(h.level, 0);
        let d = store.header().dims;
        assert_eq!(h.display.iter().sum::<u64>(), d[0] * d[1] * d[2]);
        assert_eq!(h.total(), d[0] * d[1] * d[2]);
        assert_eq!(h.range[0], 0.0);
        assert!(h.display.iter().filter(|&&b| b > 0).count() > 1);
        // u8: one fine bin per value.
        assert_eq!((h.start, h.width), (0.0, 1.0));
    }

    #[test]
    fn every_voxel_type_is_counted_where_its_value_lies() {
        for ty in [
            VoxelType::U8,
            VoxelType::U16,
            VoxelType::I16,
            VoxelType::F32,
        ] {
            let store = store_in_memory(
                "p".as_ref(),
                // 23: rows of 8 and 7 voxels (the u8 count takes four at a time).
                &mut Phantom::new([23, 20, 16], ty, 5),
                WriteOptions {
                    brick: 8,
                    ..WriteOptions::default()
                },
            )
            .unwrap();
            let h = store_histogram(&store).unwrap();
            let mut values = Vec::new();
            for i in 0..store.grid().brick_count() {
                let b = store.read_brick(i).unwrap();
                let bb = *b.bbox();
                let halo = store.header().halo as u64;
                for z in 0..bb.core[2] {
                    for y in 0..bb.core[1] {
                        for x in 0..bb.core[0] {
                            let at =
                                ((z + halo) * bb.padded[1] + y + halo) * bb.padded[0] + x + halo;
                            values.push(b.data().get(at as usize));
                        }
                    }
                }
            }
            // Voxel by voxel into the same bins: the per-value counting of integers changes
            // nothing.
            let hd = store.header();
            let mut want = Histogram::empty(ty, hd.value_min, hd.value_max);
            for v in values {
                want.count(v, 1);
            }
            assert_eq!(h.fine, want.fine, "{ty:?}");
            assert_eq!(h.display, want.display, "{ty:?}");
            assert_eq!(h.total(), 23 * 20 * 16, "{ty:?}");
        }
    }

    #[test]
    fn integer_bins_hold_whole_values() {
        let h = Histogram::of_values(VoxelType::I16, [-3024.0, -2000.0, -1000.0, 3071.0]);
        assert_eq!(h.width, 2.0);
        assert_eq!(h.start, -3024.0);
        for v in [-3024.0, -2000.0, -1000.0, 3071.0] {
            let i = h.bin_of(v);
            assert_eq!(h.fine[i], 1, "{v}");
            assert!(h.bin_lo(i) <= v && v < h.bin_lo(i) + h.width);
        }
        let h = Histogram::of_values(VoxelType::U8, [0.0, 255.0]);
        assert_eq!((h.fine.len(), h.width), (256, 1.0));
    }
}
