//! The histogram the page draws under its range sliders: the core voxels of the store's
//! coarsest level (a level that fits in about a brick, so it is read in milliseconds).

use brickcast_store::{Storage, Store, StoreError};

/// Bins of the histogram.
pub const BINS: usize = 128;

/// Voxels counted at most (more are sampled with a stride).
const MAX_VOXELS: u64 = 1 << 24;

/// Counts of the coarsest level's finite voxels in [`BINS`] equal bins over the store's value
/// range `[min(0, vmin), vmax]`, and that range.
pub fn histogram<S: Storage>(store: &Store<S>) -> Result<(Vec<u64>, [f64; 2]), StoreError> {
    let h0 = store.header();
    let lo = h0.value_min.min(0.0);
    let hi = if h0.value_max > lo {
        h0.value_max
    } else {
        lo + 1.0
    };
    let coarsest = store.level_count().saturating_sub(1);
    let level;
    let s = if coarsest == 0 {
        store
    } else {
        level = store.level(coarsest)?;
        &level
    };
    let d = s.header().dims;
    let voxels = d[0] * d[1] * d[2];
    let stride = voxels.div_ceil(MAX_VOXELS).max(1) as usize;
    let mut bins = vec![0u64; BINS];
    let halo = s.header().halo as u64;
    for i in 0..s.grid().brick_count() {
        let brick = s.read_brick(i)?;
        let bb = *brick.bbox();
        let data = brick.data();
        let (px, py) = (bb.padded[0], bb.padded[1]);
        let mut n = 0usize;
        for z in 0..bb.core[2] {
            for y in 0..bb.core[1] {
                let row = ((z + halo) * py + (y + halo)) * px + halo;
                for x in 0..bb.core[0] {
                    // Every stride-th voxel.
                    n += 1;
                    if n < stride {
                        continue;
                    }
                    n = 0;
                    let v = data.get((row + x) as usize);
                    if !v.is_finite() {
                        continue;
                    }
                    let t = ((v - lo) / (hi - lo) * BINS as f64).floor();
                    bins[(t.max(0.0) as usize).min(BINS - 1)] += 1;
                }
            }
        }
    }
    Ok((bins, [lo, hi]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_store::{store_in_memory, Phantom, VoxelType, WriteOptions};

    #[test]
    fn counts_every_voxel_of_the_coarsest_level_once() {
        let store = store_in_memory(
            "p".as_ref(),
            &mut Phantom::new([40, 36, 20], VoxelType::U8, 3),
            WriteOptions {
                brick: 8,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        let (bins, range) = histogram(&store).unwrap();
        let top = store.level(store.level_count() - 1).unwrap();
        let d = top.header().dims;
        assert_eq!(bins.iter().sum::<u64>(), d[0] * d[1] * d[2]);
        assert_eq!(range[0], 0.0);
        assert!(bins.iter().filter(|&&b| b > 0).count() > 1);
    }
}
