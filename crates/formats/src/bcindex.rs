//! The sidecar index of an image read in place (`brickcast index`): every brick's value range
//! at every level, so that transparent bricks are skipped before they are read and the default
//! value range is the data's. Byte for byte in `docs/format.md` § Sidecar index.
//!
//! An index belongs to one image, one selection (level offset, channel, time) and one brick
//! geometry (K, halo). It records a *fingerprint* of what it depends on (every level's array
//! metadata, the selection, the geometry) and, for local images, a *stamp* of the chunk files
//! (count, bytes, newest modification time per level); an index whose fingerprint or stamp no
//! longer matches the image is ignored with a warning.
//!
//! Where it lives ([`index_locations`]): `-o PATH` when given; else beside the image
//! (`IMAGE.bcindex`, or `IMAGE.c1.t0.l0.bcindex` for another selection); for URLs and images in
//! directories that cannot be written, in the user's cache directory
//! (`$XDG_CACHE_HOME/brickcast/index/`, else `~/.cache/brickcast/index/`) under a hash of the
//! image's path or URL and selection. Never inside the image.

use std::path::{Path, PathBuf};

use brickcast_store::{BrickRange, VoxelType};

/// The first 8 bytes of an index file.
pub const INDEX_MAGIC: [u8; 8] = *b"BCINDEX\0";
/// The version this build writes and reads.
pub const INDEX_VERSION: u32 = 1;
/// Bytes before the fingerprint.
const FIXED: usize = 64;
/// Most bytes a fingerprint or stamp may take (a refusal beyond: not an index of ours).
const MAX_TEXT: u64 = 1 << 20;

/// An index's contents.
#[derive(Clone, Debug, PartialEq)]
pub struct BrickIndex {
    pub voxel_type: VoxelType,
    pub brick: u32,
    pub halo: u32,
    /// Level 0's smallest and largest finite value (NaN, NaN: none).
    pub value_range: [f64; 2],
    pub fingerprint: String,
    pub stamp: Option<String>,
    /// Per level, per brick.
    pub ranges: Vec<Vec<BrickRange>>,
}

impl BrickIndex {
    /// The file's bytes (`docs/format.md` § Sidecar index).
    pub fn encode(&self) -> Vec<u8> {
        let fp = self.fingerprint.as_bytes();
        let st = self.stamp.as_deref().unwrap_or("").as_bytes();
        let bricks: usize = self.ranges.iter().map(Vec::len).sum();
        let mut b = Vec::with_capacity(FIXED + fp.len() + st.len() + 8 * bricks + 12);
        b.extend_from_slice(&INDEX_MAGIC);
        b.extend_from_slice(&INDEX_VERSION.to_le_bytes());
        b.extend_from_slice(&(self.voxel_type.code() as u32).to_le_bytes());
        b.extend_from_slice(&self.brick.to_le_bytes());
        b.extend_from_slice(&self.halo.to_le_bytes());
        b.extend_from_slice(&(self.ranges.len() as u32).to_le_bytes());
        b.extend_from_slice(&(self.stamp.is_some() as u32).to_le_bytes());
        b.extend_from_slice(&self.value_range[0].to_le_bytes());
        b.extend_from_slice(&self.value_range[1].to_le_bytes());
        b.extend_from_slice(&(fp.len() as u64).to_le_bytes());
        b.extend_from_slice(&(st.len() as u64).to_le_bytes());
        debug_assert_eq!(b.len(), FIXED);
        b.extend_from_slice(fp);
        b.extend_from_slice(st);
        for level in &self.ranges {
            b.extend_from_slice(&(level.len() as u64).to_le_bytes());
            for r in level {
                let (lo, hi) = if r.finite {
                    (r.min as f32, r.max as f32)
                } else {
                    (f32::NAN, f32::NAN)
                };
                b.extend_from_slice(&lo.to_le_bytes());
                b.extend_from_slice(&hi.to_le_bytes());
            }
        }
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    /// Decodes an index file's bytes; the error says what is wrong (the caller names the
    /// file).
    pub fn decode(b: &[u8]) -> Result<BrickIndex, String> {
        if b.len() < FIXED + 4 || b[..8] != INDEX_MAGIC {
            return Err("not a brickcast index (bad magic)".into());
        }
        let (body, tail) = b.split_at(b.len() - 4);
        let crc = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
        if crc32fast::hash(body) != crc {
            return Err("checksum mismatch (the index is damaged)".into());
        }
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().expect("4 bytes"));
        let u64_at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"));
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"));
        let version = u32_at(8);
        if version != INDEX_VERSION {
            return Err(format!(
                "index version {version} (this build reads {INDEX_VERSION})"
            ));
        }
        let voxel_type = u8::try_from(u32_at(12))
            .ok()
            .and_then(VoxelType::from_code)
            .ok_or_else(|| format!("unknown voxel type code {}", u32_at(12)))?;
        let (brick, halo, levels, flags) = (u32_at(16), u32_at(20), u32_at(24), u32_at(28));
        let value_range = [f64_at(32), f64_at(40)];
        let (fl, sl) = (u64_at(48), u64_at(56));
        if fl > MAX_TEXT || sl > MAX_TEXT {
            return Err("fingerprint or stamp too long".into());
        }
        let mut o = FIXED;
        let text = |o: usize, n: u64| -> Result<String, String> {
            let end = o + n as usize;
            let s = body.get(o..end).ok_or("truncated")?;
            String::from_utf8(s.to_vec()).map_err(|_| "fingerprint is not UTF-8".to_string())
        };
        let fingerprint = text(o, fl)?;
        o += fl as usize;
        let stamp = text(o, sl)?;
        o += sl as usize;
        let mut ranges = Vec::with_capacity(levels.min(64) as usize);
        for l in 0..levels {
            let n = body
                .get(o..o + 8)
                .map(|s| u64::from_le_bytes(s.try_into().expect("8 bytes")))
                .ok_or_else(|| format!("truncated at level {l}"))?;
            o += 8;
            let need = n.checked_mul(8).filter(|&n| n <= (body.len() - o) as u64);
            let need = need.ok_or_else(|| format!("level {l}: {n} bricks do not fit the file"))?;
            let level = body[o..o + need as usize]
                .chunks_exact(8)
                .map(|c| {
                    let lo = f32::from_le_bytes(c[..4].try_into().expect("4 bytes"));
                    let hi = f32::from_le_bytes(c[4..].try_into().expect("4 bytes"));
                    if lo.is_nan() || hi.is_nan() {
                        BrickRange {
                            min: 0.0,
                            max: 0.0,
                            finite: false,
                        }
                    } else {
                        BrickRange {
                            min: lo as f64,
                            max: hi as f64,
                            finite: true,
                        }
                    }
                })
                .collect();
            o += need as usize;
            ranges.push(level);
        }
        if o != body.len() {
            return Err(format!("{} unexpected bytes at the end", body.len() - o));
        }
        Ok(BrickIndex {
            voxel_type,
            brick,
            halo,
            value_range,
            fingerprint,
            stamp: (flags & 1 == 1).then_some(stamp),
            ranges,
        })
    }
}

/// Which part of an image an index describes, as it enters the file name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Selection {
    pub first_level: u32,
    pub channel: u64,
    pub time: u64,
}

impl Selection {
    fn suffix(&self) -> String {
        if *self == Selection::default() {
            ".bcindex".into()
        } else {
            format!(
                ".c{}.t{}.l{}.bcindex",
                self.channel, self.time, self.first_level
            )
        }
    }
}

/// The user's cache directory for indexes: `$XDG_CACHE_HOME/brickcast/index`, else
/// `$HOME/.cache/brickcast/index`; `None` without either variable.
pub fn cache_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|v| !v.is_empty())
                .map(|h| PathBuf::from(h).join(".cache"))
        })?;
    Some(base.join("brickcast").join("index"))
}

/// FNV-1a, 64 bits: a stable name for an image in the cache directory.
fn fnv64(s: &str) -> u64 {
    s.bytes().fold(0xcbf29ce484222325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

/// Where an index of `image` (a path or URL) for `sel` is looked for, in order: beside the
/// image (local images only), then in the cache directory.
pub fn index_locations(image: &str, sel: Selection) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let url = brickcast_store::is_url(image);
    let key = if url {
        image.trim_end_matches('/').to_string()
    } else {
        let p = Path::new(image.trim_end_matches('/'));
        let p = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        out.push(PathBuf::from(format!("{}{}", p.display(), sel.suffix())));
        p.display().to_string()
    };
    if let Some(dir) = cache_dir() {
        let name = key.rsplit('/').find(|s| !s.is_empty()).unwrap_or("image");
        let safe: String = name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .take(64)
            .collect();
        let h = fnv64(&format!("{key}{}", sel.suffix()));
        out.push(dir.join(format!("{safe}.{h:016x}{}", sel.suffix())));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> BrickIndex {
        BrickIndex {
            voxel_type: VoxelType::U16,
            brick: 32,
            halo: 2,
            value_range: [3.0, 4000.0],
            fingerprint: "{\"levels\":[]}".into(),
            stamp: Some("0:12:345:678".into()),
            ranges: vec![
                vec![
                    BrickRange {
                        min: 3.0,
                        max: 4000.0,
                        finite: true,
                    },
                    BrickRange {
                        min: 0.0,
                        max: 0.0,
                        finite: false,
                    },
                ],
                vec![BrickRange {
                    min: 7.0,
                    max: 7.0,
                    finite: true,
                }],
            ],
        }
    }

    #[test]
    fn an_index_round_trips_and_every_damage_is_refused() {
        let i = sample();
        let b = i.encode();
        assert_eq!(b.len(), 64 + 13 + 12 + (8 + 16) + (8 + 8) + 4);
        assert_eq!(BrickIndex::decode(&b).unwrap(), i);
        let no_stamp = BrickIndex {
            stamp: None,
            ..sample()
        };
        assert_eq!(BrickIndex::decode(&no_stamp.encode()).unwrap(), no_stamp);
        for at in 0..b.len() {
            let mut d = b.clone();
            d[at] ^= 0x20;
            assert!(BrickIndex::decode(&d).is_err(), "byte {at} flipped");
        }
        for n in 0..b.len() {
            assert!(BrickIndex::decode(&b[..n]).is_err(), "cut at {n}");
        }
    }

    #[test]
    fn locations_are_beside_the_image_then_in_the_cache() {
        let l = index_locations("/nonexistent/brain.ome.zarr/", Selection::default());
        assert_eq!(l[0], PathBuf::from("/nonexistent/brain.ome.zarr.bcindex"));
        let sel = Selection {
            channel: 1,
            ..Selection::default()
        };
        let l = index_locations("/nonexistent/brain.ome.zarr", sel);
        assert_eq!(
            l[0],
            PathBuf::from("/nonexistent/brain.ome.zarr.c1.t0.l0.bcindex")
        );
        let u = index_locations("https://example.org/data/x.ome.zarr", Selection::default());
        if cache_dir().is_some() {
            assert_eq!(u.len(), 1, "a URL has no place beside it");
            let name = u[0].file_name().unwrap().to_string_lossy().to_string();
            assert!(
                name.starts_with("x.ome.zarr.") && name.ends_with(".bcindex"),
                "{name}"
            );
        }
    }
}
