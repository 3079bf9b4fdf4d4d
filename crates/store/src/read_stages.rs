//! Where a reader's time goes, stage by stage, for `--stats`.

use std::time::Duration;

/// Time spent in each stage of getting bricks from storage, summed over the bricks (and, in
/// the stats, over the reader threads: thread time, not wall-clock time).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReadStages {
    /// `pread` into the reader's buffer (none for a mapped brick: its bytes are read where
    /// they lie, and the page faults that bring them in fall in `verify`).
    pub read: Duration,
    /// The CRC-32 of the stored bytes.
    pub verify: Duration,
    /// Bytes to voxels: a view of the mapping, a copy into a voxel buffer, or decompression
    /// (with the CRC of the decoded voxels); and building the [`crate::Brick`].
    pub decode: Duration,
}

impl ReadStages {
    /// Adds `other`'s times to these.
    pub fn add(&mut self, other: &ReadStages) {
        self.read += other.read;
        self.verify += other.verify;
        self.decode += other.decode;
    }
}
