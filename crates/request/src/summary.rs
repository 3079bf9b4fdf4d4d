//! [`StoreSummary`]: what a store is, with the keys that `brickcast info --json` prints and
//! Python's `Renderer.info()` returns.

use brickcast_store::{Storage, Store, StoreError};
use serde::{Deserialize, Serialize};

/// One level of a store.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelSummary {
    pub level: u32,
    /// Voxels along x, y, z.
    pub dims: [u64; 3],
    /// The same as a NumPy shape: z, y, x.
    pub shape: [u64; 3],
    pub spacing: [f64; 3],
    /// World position of the level's voxel 0 (docs/format.md § Levels).
    pub offset: [f64; 3],
    pub bricks: u64,
    /// Bytes of the level's bricks as stored.
    pub bytes: u64,
}

/// A store's header, bricks, codecs and levels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoreSummary {
    pub path: String,
    pub format_version: u32,
    /// Voxels along x, y, z.
    pub dims: [u64; 3],
    /// The same as a NumPy shape: z, y, x.
    pub shape: [u64; 3],
    /// `u8`, `u16`, `i16` or `f32`.
    pub voxel_type: String,
    /// The NumPy dtype of the voxels (`uint16`).
    pub dtype: String,
    pub spacing: [f64; 3],
    pub origin: [f64; 3],
    pub brick_size: u32,
    pub halo: u32,
    pub value_min: f64,
    pub value_max: f64,
    /// `[value_min, value_max]`: the finite voxels' range (the default transfer-function
    /// range is `[min(0, value_min), value_max]`).
    pub value_range: [f64; 2],
    /// Bricks along x, y, z at level 0.
    pub brick_grid: [u64; 3],
    /// Bricks at level 0.
    pub brick_count: u64,
    pub data_offset: u64,
    pub data_bytes: u64,
    pub file_size: u64,
    /// Level-0 bricks of a single value.
    pub constant_bricks: u64,
    pub constant_fraction: f64,
    /// Bricks per codec over every level (`none`, `lz4`, `zstd`), in that order.
    pub codecs: Vec<(String, u64)>,
    /// Decoded bytes of every brick.
    pub decoded_bytes: u64,
    /// Decoded bytes over stored bytes.
    pub compression_ratio: f64,
    pub level_count: u32,
    /// Bricks in all levels.
    pub total_brick_count: u64,
    pub levels: Vec<LevelSummary>,
    /// Channels of the store (1 but for a store of several; `docs/format.md` § Channels).
    pub channels: u32,
    /// Each channel's value range over level 0 (one entry per channel).
    pub channel_ranges: Vec<[f64; 2]>,
}

fn zyx(d: [u64; 3]) -> [u64; 3] {
    [d[2], d[1], d[0]]
}

impl StoreSummary {
    /// The summary of `store`, reading only its header and index.
    pub fn of<S: Storage>(store: &Store<S>) -> Result<StoreSummary, StoreError> {
        let h = store.header();
        let g = store.grid();
        let constant = store.constant_bricks();
        let mut codecs = [0u64; 3];
        let mut decoded = 0u64;
        for l in 0..store.level_count() {
            let v = store.level(l)?;
            for (n, c) in codecs.iter_mut().zip(v.codec_counts()) {
                *n += c;
            }
            decoded += v.decoded_sizes().iter().sum::<u64>();
        }
        let stored = store.file_header().data_bytes;
        Ok(StoreSummary {
            path: store.path().display().to_string(),
            format_version: h.version,
            dims: h.dims,
            shape: zyx(h.dims),
            voxel_type: h.voxel_type.name().to_string(),
            dtype: h.voxel_type.numpy_name().to_string(),
            spacing: h.spacing,
            origin: h.origin,
            brick_size: h.brick,
            halo: h.halo,
            value_min: h.value_min,
            value_max: h.value_max,
            value_range: [h.value_min, h.value_max],
            brick_grid: g.counts,
            brick_count: g.brick_count(),
            data_offset: h.data_offset,
            data_bytes: h.data_bytes,
            file_size: store.file_size(),
            constant_bricks: constant,
            constant_fraction: constant as f64 / g.brick_count().max(1) as f64,
            codecs: codecs
                .iter()
                .enumerate()
                .filter(|(_, &n)| n > 0)
                .map(|(c, &n)| (brickcast_store::codec_name(c as u8).to_string(), n))
                .collect(),
            decoded_bytes: decoded,
            compression_ratio: decoded as f64 / stored.max(1) as f64,
            level_count: store.level_count(),
            total_brick_count: store.file_header().brick_count,
            levels: store
                .levels()
                .iter()
                .map(|l| LevelSummary {
                    level: l.level,
                    dims: l.dims,
                    shape: zyx(l.dims),
                    spacing: l.spacing,
                    offset: l.offset,
                    bricks: l.brick_count,
                    bytes: l.bytes,
                })
                .collect(),
            channels: store.channels(),
            channel_ranges: (0..store.channels())
                .map(|c| {
                    let (lo, hi) = store.channel_range(c);
                    [lo, hi]
                })
                .collect(),
        })
    }

    /// As JSON, with `codecs` an object (`{"none": 12}`), as `info --json` has always printed.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).expect("a summary serialises");
        v["codecs"] = self
            .codecs
            .iter()
            .map(|(c, n)| (c.clone(), serde_json::Value::from(*n)))
            .collect::<serde_json::Map<_, _>>()
            .into();
        v
    }
}
