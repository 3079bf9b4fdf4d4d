//! The fixed 256-byte store header (layout in `docs/format.md`).

use crate::error::Num;
use crate::grid::BrickGrid;
use crate::level::{level_table, max_coarser_levels, LEVEL_ENTRY_BYTES};
use crate::voxel::VoxelType;

/// File magic, bytes 0..8.
pub const MAGIC: [u8; 8] = *b"BRICKCST";
/// The newest format version this build reads and writes. A one-channel store is written as
/// version 2 ([`SINGLE_CHANNEL_VERSION`]), a store of several channels as version 3; this build
/// reads versions 1 (a store without coarser levels and without a level table), 2 and 3.
pub const FORMAT_VERSION: u32 = 3;
/// The version of a one-channel store (what every store was before channels).
pub const SINGLE_CHANNEL_VERSION: u32 = 2;
/// The most channels a store may hold (`docs/format.md` § Channels).
pub const MAX_CHANNELS: u32 = 16;
/// The oldest format version this build reads.
pub const MIN_FORMAT_VERSION: u32 = 1;
/// Size of the header in bytes.
pub const HEADER_BYTES: usize = 256;
/// Size of one index entry in bytes.
pub const INDEX_ENTRY_BYTES: usize = 40;
/// Brick data starts at a multiple of this (for aligned and direct reads).
pub const DATA_ALIGN: u64 = 4096;
/// Brick order code: bricks numbered `(bz·nby + by)·nbx + bx`, stored in that order.
pub const ORDER_ZYX: u32 = 0;

/// Header bytes that must be zero in a version-1 store: (range, what they follow).
const RESERVED_V1: [(std::ops::Range<usize>, &str); 2] =
    [(42..44, "after halo"), (152..252, "before header_crc")];
/// Header bytes that must be zero in a version-2 store.
const RESERVED_V2: [(std::ops::Range<usize>, &str); 2] =
    [(42..44, "after halo"), (160..252, "before header_crc")];
/// Header bytes that must be zero in a version-3 store (bytes 160..164 hold the channel count).
const RESERVED_V3: [(std::ops::Range<usize>, &str); 2] =
    [(42..44, "after halo"), (164..252, "before header_crc")];

/// Everything the header says about a store.
///
/// In a version-2 store, `dims` and `spacing` are level 0's and `brick_count` counts the
/// bricks of every level. A [`crate::Store`] view of one level reports that level's dims,
/// spacing and brick count here, and the file's other fields.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub version: u32,
    pub dims: [u64; 3],
    pub voxel_type: VoxelType,
    pub halo: u32,
    pub brick: u32,
    pub spacing: [f64; 3],
    /// World position of voxel (0,0,0) as given by the input (informational: the rendering model
    /// places voxel 0 at the world origin).
    pub origin: [f64; 3],
    pub value_min: f64,
    pub value_max: f64,
    pub brick_count: u64,
    pub index_offset: u64,
    pub data_offset: u64,
    pub data_bytes: u64,
    pub index_crc: u32,
    pub order: u32,
    /// Levels in the file (bytes 152..156 of a version-2 header; 1 for version 1).
    pub level_count: u32,
    /// CRC-32 of the level table (bytes 156..160 of a version-2 header; 0 for version 1).
    pub level_crc: u32,
    /// Channels C (bytes 160..164 of a version-3 header, `2..=MAX_CHANNELS`; 1 for versions 1
    /// and 2). The index has C entries per brick, channel after channel.
    pub channels: u32,
}

/// Why a header could not be decoded (the caller adds the path).
#[derive(Debug, PartialEq)]
pub enum HeaderProblem {
    Magic,
    Version(u32),
    Checksum,
    Field(String),
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().expect("4 bytes"))
}
fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"))
}
fn f64_at(b: &[u8], o: usize) -> f64 {
    f64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"))
}

impl Header {
    /// The brick grid the header describes.
    pub fn grid(&self) -> Result<BrickGrid, crate::GeometryError> {
        BrickGrid::new(self.dims, self.brick, self.halo)
    }

    /// Total file size implied by the header.
    pub fn file_size(&self) -> u64 {
        self.data_offset + self.data_bytes
    }

    /// Offset of brick data for a version-1 store with `brick_count` bricks.
    pub fn data_offset_for(brick_count: u64) -> u64 {
        Header::data_offset_after(HEADER_BYTES as u64, brick_count)
    }

    /// Offset of the index of a version-2 store of `level_count` levels: after the header and
    /// the level table.
    pub fn index_offset_for(level_count: u32) -> u64 {
        HEADER_BYTES as u64 + level_count as u64 * LEVEL_ENTRY_BYTES as u64
    }

    /// Entries in the index: one per brick and channel.
    pub fn index_entries(&self) -> u64 {
        self.brick_count.saturating_mul(self.channels.max(1) as u64)
    }

    /// Offset of brick data for an index of `brick_count` entries at `index_offset`: its end
    /// rounded up to a multiple of [`DATA_ALIGN`] (saturating, so an absurd count gives an
    /// offset no file reaches instead of wrapping).
    pub fn data_offset_after(index_offset: u64, brick_count: u64) -> u64 {
        let end = brick_count
            .saturating_mul(INDEX_ENTRY_BYTES as u64)
            .saturating_add(index_offset);
        end.div_ceil(DATA_ALIGN).saturating_mul(DATA_ALIGN)
    }

    pub fn encode(&self) -> [u8; HEADER_BYTES] {
        let mut b = [0u8; HEADER_BYTES];
        b[0..8].copy_from_slice(&MAGIC);
        b[8..12].copy_from_slice(&self.version.to_le_bytes());
        b[12..16].copy_from_slice(&(HEADER_BYTES as u32).to_le_bytes());
        for a in 0..3 {
            b[16 + 8 * a..24 + 8 * a].copy_from_slice(&self.dims[a].to_le_bytes());
        }
        b[40] = self.voxel_type.code();
        b[41] = self.halo as u8;
        b[44..48].copy_from_slice(&self.brick.to_le_bytes());
        for a in 0..3 {
            b[48 + 8 * a..56 + 8 * a].copy_from_slice(&self.spacing[a].to_le_bytes());
            b[72 + 8 * a..80 + 8 * a].copy_from_slice(&self.origin[a].to_le_bytes());
        }
        b[96..104].copy_from_slice(&self.value_min.to_le_bytes());
        b[104..112].copy_from_slice(&self.value_max.to_le_bytes());
        b[112..120].copy_from_slice(&self.brick_count.to_le_bytes());
        b[120..128].copy_from_slice(&self.index_offset.to_le_bytes());
        b[128..136].copy_from_slice(&self.data_offset.to_le_bytes());
        b[136..144].copy_from_slice(&self.data_bytes.to_le_bytes());
        b[144..148].copy_from_slice(&self.index_crc.to_le_bytes());
        b[148..152].copy_from_slice(&self.order.to_le_bytes());
        if self.version >= 2 {
            b[152..156].copy_from_slice(&self.level_count.to_le_bytes());
            b[156..160].copy_from_slice(&self.level_crc.to_le_bytes());
        }
        if self.version >= 3 {
            b[160..164].copy_from_slice(&self.channels.to_le_bytes());
        }
        let crc = crc32fast::hash(&b[..252]);
        b[252..256].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Decodes and checks a header. Checks magic, version, checksum and that every field is in
    /// range; does not check it against the file size (the reader does).
    pub fn decode(b: &[u8; HEADER_BYTES]) -> Result<Header, HeaderProblem> {
        if b[0..8] != MAGIC {
            return Err(HeaderProblem::Magic);
        }
        let version = u32_at(b, 8);
        if !(MIN_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(HeaderProblem::Version(version));
        }
        if crc32fast::hash(&b[..252]) != u32_at(b, 252) {
            return Err(HeaderProblem::Checksum);
        }
        let field = |s: String| Err(HeaderProblem::Field(s));
        let header_bytes = u32_at(b, 12);
        if header_bytes as usize != HEADER_BYTES {
            return field(format!(
                "header size {header_bytes}, expected {HEADER_BYTES}"
            ));
        }
        let voxel_type = match VoxelType::from_code(b[40]) {
            Some(t) => t,
            None => return field(format!("unknown voxel type code {}", b[40])),
        };
        let dims = [u64_at(b, 16), u64_at(b, 24), u64_at(b, 32)];
        let spacing = [f64_at(b, 48), f64_at(b, 56), f64_at(b, 64)];
        let h = Header {
            version,
            dims,
            voxel_type,
            halo: b[41] as u32,
            brick: u32_at(b, 44),
            spacing,
            origin: [f64_at(b, 72), f64_at(b, 80), f64_at(b, 88)],
            value_min: f64_at(b, 96),
            value_max: f64_at(b, 104),
            brick_count: u64_at(b, 112),
            index_offset: u64_at(b, 120),
            data_offset: u64_at(b, 128),
            data_bytes: u64_at(b, 136),
            index_crc: u32_at(b, 144),
            order: u32_at(b, 148),
            level_count: if version >= 2 { u32_at(b, 152) } else { 1 },
            level_crc: if version >= 2 { u32_at(b, 156) } else { 0 },
            channels: if version >= 3 { u32_at(b, 160) } else { 1 },
        };
        if version >= 3 && !(2..=MAX_CHANNELS).contains(&h.channels) {
            return field(format!(
                "channel count {} (a version-3 store has 2..={MAX_CHANNELS} channels; one \
                 channel is version 2)",
                h.channels
            ));
        }
        let grid = match h.grid() {
            Ok(g) => g,
            Err(e) => return field(e.to_string()),
        };
        if spacing.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return field(format!(
                "spacing {},{},{} must be finite and positive",
                Num(spacing[0]),
                Num(spacing[1]),
                Num(spacing[2])
            ));
        }
        if h.order != ORDER_ZYX {
            return field(format!("unknown brick order {}", h.order));
        }
        if version == 1 {
            if h.brick_count != grid.brick_count() {
                return field(format!(
                    "brick count {} does not match dims and brick size ({} expected)",
                    h.brick_count,
                    grid.brick_count()
                ));
            }
        } else {
            let max = max_coarser_levels(dims) + 1;
            if !(1..=max).contains(&h.level_count) {
                return field(format!(
                    "level count {} (a {}x{}x{} volume has 1..={max} levels)",
                    h.level_count, dims[0], dims[1], dims[2]
                ));
            }
            let total: u64 = match level_table(dims, spacing, h.brick, h.halo, h.level_count) {
                Ok(t) => t.iter().map(|(e, _)| e.brick_count).sum(),
                Err(e) => return field(e.to_string()),
            };
            if h.brick_count != total {
                return field(format!(
                    "brick count {} does not match dims, brick size and {} levels ({total} \
                     expected)",
                    h.brick_count, h.level_count
                ));
            }
        }
        let index_offset = if version == 1 {
            HEADER_BYTES as u64
        } else {
            Header::index_offset_for(h.level_count)
        };
        if h.index_offset != index_offset {
            return field(format!(
                "index offset {} (expected {index_offset})",
                h.index_offset
            ));
        }
        let data_offset = Header::data_offset_after(index_offset, h.index_entries());
        if h.data_offset != data_offset {
            return field(format!(
                "data offset {} (expected {data_offset})",
                h.data_offset
            ));
        }
        if h.data_offset.checked_add(h.data_bytes).is_none() {
            return field(format!(
                "data size {} overflows the file size",
                h.data_bytes
            ));
        }
        let (lo, hi) = (h.value_min, h.value_max);
        if !(lo.is_finite() && hi.is_finite()) {
            return field(format!(
                "value range [{}, {}] is not finite (non-finite voxels are not counted; a store \
                 written before that rule must be converted again)",
                Num(lo),
                Num(hi)
            ));
        }
        if lo > hi {
            return field(format!(
                "value range [{}, {}]: value_min is greater than value_max",
                Num(lo),
                Num(hi)
            ));
        }
        let reserved = match version {
            1 => RESERVED_V1,
            2 => RESERVED_V2,
            _ => RESERVED_V3,
        };
        for (range, name) in reserved {
            if let Some(at) = range.clone().find(|&i| b[i] != 0) {
                return field(format!(
                    "reserved bytes {}..{} ({name}) are not zero (byte {at} is {:#04x})",
                    range.start, range.end, b[at]
                ));
            }
        }
        Ok(h)
    }
}

/// One brick's entry in the index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IndexEntry {
    /// Absolute file offset of the brick's first byte.
    pub offset: u64,
    /// Length in bytes.
    pub length: u64,
    /// Minimum voxel value over the stored box (core and halo).
    pub min: f64,
    /// Maximum voxel value over the stored box (core and halo).
    pub max: f64,
    /// CRC-32 (IEEE) of the brick's bytes.
    pub crc: u32,
    /// Bit 0 ([`FLAG_CONSTANT`]): every stored voxel has the same (finite) value. Bit 1
    /// ([`FLAG_NO_FINITE`]): no stored voxel is finite. Other bits are zero.
    pub flags: u32,
}

/// Flag bit: the brick is constant (every stored voxel has the same finite value, `min`).
pub const FLAG_CONSTANT: u32 = 1;
/// Flag bit: the brick holds no finite voxel (f32 only: every stored voxel is NaN or ±∞);
/// `min = max = 0` then, and carry no meaning. Every sample in such a brick is transparent.
pub const FLAG_NO_FINITE: u32 = 2;
/// Every flag bit this version defines.
pub const KNOWN_FLAGS: u32 = FLAG_CONSTANT | FLAG_NO_FINITE;
/// Flag bits 8..15 of a version-2 index entry: the brick's codec.
pub const CODEC_MASK: u32 = 0xff00;
/// Codec 0: the brick is stored as is (its length is the geometry's).
pub const CODEC_NONE: u8 = 0;

impl IndexEntry {
    /// The entry of a brick of several channels taken whole, from its planes' entries: the first
    /// plane's offset, the summed length, the union of the finite ranges (`NO_FINITE` when no
    /// plane has a finite voxel), no `CONSTANT` flag, the largest codec code (0 only when every
    /// plane is stored as is) and no CRC (each plane has its own).
    pub(crate) fn whole(planes: &[IndexEntry]) -> IndexEntry {
        let range = planes
            .iter()
            .filter(|e| e.has_finite())
            .map(|e| (e.min, e.max))
            .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)));
        let codec = planes
            .iter()
            .map(|e| e.flags & CODEC_MASK)
            .max()
            .unwrap_or(0);
        let (min, max) = range.unwrap_or((0.0, 0.0));
        IndexEntry {
            offset: planes[0].offset,
            length: planes.iter().map(|e| e.length).sum(),
            min,
            max,
            crc: 0,
            flags: codec | if range.is_none() { FLAG_NO_FINITE } else { 0 },
        }
    }

    pub fn is_constant(&self) -> bool {
        self.flags & FLAG_CONSTANT != 0
    }

    /// The brick's codec (flag bits 8..15; version 2), [`CODEC_NONE`] for a brick stored as is.
    pub fn codec(&self) -> u8 {
        ((self.flags & CODEC_MASK) >> 8) as u8
    }

    /// Whether the brick holds at least one finite voxel (false: [`FLAG_NO_FINITE`]).
    pub fn has_finite(&self) -> bool {
        self.flags & FLAG_NO_FINITE == 0
    }

    /// Checks the entry's value range and flags on their own (the reader checks offset and
    /// length against the file and the geometry): returns what is wrong.
    pub fn check_values(&self, ty: VoxelType) -> Result<(), String> {
        let (lo, hi) = (self.min, self.max);
        let range = || format!("value range [{}, {}]", Num(lo), Num(hi));
        if self.flags & !KNOWN_FLAGS != 0 {
            return Err(format!(
                "unknown flag bits {:#x} (flags {:#x}; only bits 0 and 1 are defined)",
                self.flags & !KNOWN_FLAGS,
                self.flags
            ));
        }
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(format!("{} is not finite", range()));
        }
        if lo > hi {
            return Err(format!("{}: min is greater than max", range()));
        }
        if let Some((tlo, thi)) = ty.integer_range() {
            if lo < tlo || hi > thi || lo.fract() != 0.0 || hi.fract() != 0.0 {
                return Err(format!("{} is not a range of {ty} values", range()));
            }
        }
        if !self.has_finite() {
            if ty != VoxelType::F32 {
                return Err(format!(
                    "flagged as holding no finite voxel, but {ty} voxels are always finite"
                ));
            }
            if self.is_constant() {
                return Err("flagged both constant and as holding no finite voxel".into());
            }
            if lo != 0.0 || hi != 0.0 {
                return Err(format!(
                    "flagged as holding no finite voxel, but its {} is not [0, 0]",
                    range()
                ));
            }
        }
        if self.is_constant() && lo != hi {
            return Err(format!(
                "flagged constant, but its {} is not one value",
                range()
            ));
        }
        Ok(())
    }

    pub fn encode(&self, out: &mut [u8]) {
        out[0..8].copy_from_slice(&self.offset.to_le_bytes());
        out[8..16].copy_from_slice(&self.length.to_le_bytes());
        out[16..24].copy_from_slice(&self.min.to_le_bytes());
        out[24..32].copy_from_slice(&self.max.to_le_bytes());
        out[32..36].copy_from_slice(&self.crc.to_le_bytes());
        out[36..40].copy_from_slice(&self.flags.to_le_bytes());
    }

    pub fn decode(b: &[u8]) -> IndexEntry {
        IndexEntry {
            offset: u64_at(b, 0),
            length: u64_at(b, 8),
            min: f64_at(b, 16),
            max: f64_at(b, 24),
            crc: u32_at(b, 32),
            flags: u32_at(b, 36),
        }
    }
}
