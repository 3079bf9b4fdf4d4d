//! Stores of several channels (`docs/format.md` § Channels): a brick's planes, each with its own
//! index entry, verified and decoded together; a channel's value range.

use crate::brick::{Brick, BrickData};
use crate::codec::{codec_name, decode_with};
use crate::error::StoreError;
use crate::header::{IndexEntry, CODEC_NONE};
use crate::reader::Store;
use crate::storage::Storage;

impl<S: Storage> Store<S> {
    /// Channels C of the store (1 but for a version-3 store; `docs/format.md` § Channels).
    pub fn channels(&self) -> u32 {
        self.file.header.channels.max(1)
    }
    /// The index entry of channel `c`'s plane of brick `brick` of this level (for one channel,
    /// [`Store::entry`]): its own offset, length, CRC and value range.
    pub fn channel_entry(&self, brick: u64, c: u32) -> &IndexEntry {
        if self.file.planes.is_empty() {
            return self.entry(brick);
        }
        let n = self.channels() as usize;
        &self.file.planes[(self.first + brick as usize) * n + c as usize]
    }
    /// Channel `c`'s value range over level 0: the union of its planes' finite ranges
    /// (`[0, 0]` when it has no finite voxel); for one channel, the header's range.
    pub fn channel_range(&self, c: u32) -> (f64, f64) {
        match self.file.channel_ranges.get(c as usize) {
            Some(&r) if self.channels() > 1 => r,
            _ => (self.file.header.value_min, self.file.header.value_max),
        }
    }
    /// [`Store::verify`] for a brick of several channels: the bytes are its planes one after
    /// another, each checked against its own entry's CRC.
    pub(crate) fn verify_planes(&self, brick: u64, bytes: &[u8]) -> Result<(), StoreError> {
        let whole = self.entry(brick);
        let mut at = 0usize;
        for c in 0..self.channels() {
            let e = self.channel_entry(brick, c);
            let part = bytes.get(at..at + e.length as usize).unwrap_or(&[]);
            let computed = crc32fast::hash(part);
            if computed != e.crc || bytes.len() as u64 != whole.length {
                return Err(self.checksum_error(brick, e, computed));
            }
            at += e.length as usize;
        }
        Ok(())
    }

    /// Decodes a verified brick of several channels: each plane by its own codec, into one
    /// buffer of every plane (channel 0 first).
    pub(crate) fn decode_planes(
        &self,
        brick: u64,
        bytes: &[u8],
        spare: Option<BrickData>,
    ) -> Result<Brick, StoreError> {
        let ty = self.header.voxel_type;
        let whole = *self.entry(brick);
        let data = if whole.codec() == CODEC_NONE {
            BrickData::from_le_bytes_reusing(ty, bytes, spare)
        } else {
            let plane = self.grid.brick_bytes(brick, ty);
            let mut all = Vec::with_capacity((plane * self.channels() as u64) as usize);
            let mut at = 0usize;
            for c in 0..self.channels() {
                let e = *self.channel_entry(brick, c);
                let part = &bytes[at..at + e.length as usize];
                at += e.length as usize;
                if e.codec() == CODEC_NONE {
                    all.extend_from_slice(part);
                    continue;
                }
                decode_with(e.codec(), part, plane, |v| all.extend_from_slice(v)).map_err(|p| {
                    StoreError::BrickDecode {
                        path: self.path().to_path_buf(),
                        brick,
                        level: self.level,
                        offset: e.offset,
                        codec: codec_name(e.codec()),
                        what: format!("channel {c}: {p}"),
                    }
                })?;
            }
            BrickData::from_le_bytes_reusing(ty, &all, spare)
        };
        self.brick_of(brick, data)
    }
}
