//! Errors of the store, one enum per concern.
//!
//! Every variant carries the file (or storage name) it concerns, and brick errors carry the
//! brick index and byte offset, so that the `Display` form is a complete one-line diagnosis.

use std::fmt;
use std::io;
use std::path::PathBuf;

/// A number as an error message prints it: plain decimal when that is short, scientific
/// notation otherwise (`1e300`, not 301 digits), so that every message stays one short line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Num<T>(pub T);

impl<T: Copy + Into<f64> + fmt::Display + fmt::LowerExp> fmt::Display for Num<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.into().abs();
        if a == 0.0 || !a.is_finite() || (1e-4..1e15).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// ` of level l` after a brick number, for bricks of a coarser level (level 0's bricks are
/// named as in a store without levels).
pub(crate) struct OfLevel(pub u32);

impl fmt::Display for OfLevel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            0 => Ok(()),
            l => write!(f, " of level {l}"),
        }
    }
}

/// Longest excerpt of an input's text that an error message quotes, in characters.
const EXCERPT_CHARS: usize = 48;

/// Text from an input file as an error message quotes it: at most [`EXCERPT_CHARS`]
/// characters (then `…`), control characters escaped (and counted as escaped), so a message
/// stays one short line.
pub(crate) fn excerpt(s: &str) -> String {
    let mut out = String::new();
    let mut n = 0;
    for c in s.chars() {
        let esc: Vec<char> = if c.is_control() {
            c.escape_default().collect()
        } else {
            vec![c]
        };
        if n + esc.len() > EXCERPT_CHARS {
            out.push('…');
            break;
        }
        n += esc.len();
        out.extend(esc);
    }
    out
}

/// An error reading or validating a brick store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{path}: not a brickcast store (bad magic)")]
    NotAStore { path: PathBuf },
    #[error("{path}: store format version {found} is not supported (this build reads versions 1 and {supported})")]
    Version {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("{path}: truncated: {what} needs {needed} bytes but the file has {actual}")]
    Truncated {
        path: PathBuf,
        what: &'static str,
        needed: u64,
        actual: u64,
    },
    #[error("{path}: header checksum mismatch (header is corrupt)")]
    HeaderChecksum { path: PathBuf },
    #[error("{path}: index checksum mismatch (brick index is corrupt)")]
    IndexChecksum { path: PathBuf },
    #[error("{path}: invalid header: {what}")]
    BadHeader { path: PathBuf, what: String },
    #[error("{path}: level table checksum mismatch (level table is corrupt)")]
    LevelChecksum { path: PathBuf },
    #[error("{path}: level {level}: invalid level table entry: {what}")]
    BadLevel {
        path: PathBuf,
        level: u32,
        what: String,
    },
    /// [`crate::Store::level`] was asked for a level the store does not have.
    #[error("{path}: no level {level} (the store has {count} level{}: 0..={})", if *count == 1 { "" } else { "s" }, count - 1)]
    NoSuchLevel {
        path: PathBuf,
        level: u32,
        count: u32,
    },
    #[error("{path}: brick {brick}{}: index entry points outside the file (offset {offset}, length {length}, file size {file_size})", OfLevel(*level))]
    IndexOutOfBounds {
        path: PathBuf,
        brick: u64,
        /// The level the brick belongs to (its index is local to that level).
        level: u32,
        offset: u64,
        length: u64,
        file_size: u64,
    },
    #[error("{path}: brick {brick}{}: invalid index entry: {what}", OfLevel(*level))]
    BadIndexEntry {
        path: PathBuf,
        brick: u64,
        level: u32,
        what: String,
    },
    #[error("{path}: brick {brick}{} at offset {offset}: checksum mismatch (stored {stored:08x}, computed {computed:08x})", OfLevel(*level))]
    BrickChecksum {
        path: PathBuf,
        brick: u64,
        level: u32,
        offset: u64,
        stored: u32,
        computed: u32,
    },
    /// A compressed brick's stored bytes passed their checksum but did not decode to its
    /// voxels (corrupt stream, wrong decoded length, or decoded voxels failing their own
    /// checksum: docs/format.md § Compressed bricks).
    #[error("{path}: brick {brick}{} at offset {offset}: {codec}: {what}", OfLevel(*level))]
    BrickDecode {
        path: PathBuf,
        brick: u64,
        level: u32,
        offset: u64,
        codec: &'static str,
        what: String,
    },
    /// Reading a brick's bytes failed. For a brick of a coarser level, `brick` is its index
    /// within the level and `offset` says where it is in the file.
    #[error("{path}: brick {brick} at offset {offset}: read failed: {source}")]
    BrickRead {
        path: PathBuf,
        brick: u64,
        offset: u64,
        #[source]
        source: io::Error,
    },
}

/// An error in the geometry of a volume (dimensions, brick size, halo).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error("dimensions {0}x{1}x{2}: every dimension must be at least 1")]
    ZeroDim(u64, u64, u64),
    #[error("dimensions {0}x{1}x{2}: voxel count overflows")]
    Overflow(u64, u64, u64),
    #[error("dimension {0} exceeds the supported maximum of {max}", max = crate::MAX_DIM)]
    TooLarge(u64),
    #[error("brick size {0} is outside {min}..={max}", min = crate::MIN_BRICK, max = crate::MAX_BRICK)]
    BrickSize(u32),
    #[error("halo {0} is outside 1..={max}", max = crate::MAX_HALO)]
    Halo(u32),
    #[error("spacing {},{},{}: every spacing must be finite and positive", Num(*.0), Num(*.1), Num(*.2))]
    Spacing(f64, f64, f64),
    #[error("{requested} coarser levels: a {}x{}x{} volume has at most {max} (level {max} is 1x1x1)", dims[0], dims[1], dims[2])]
    Levels {
        requested: u32,
        dims: [u64; 3],
        max: u32,
    },
    #[error("spacing {},{},{}: level {level}'s spacing (2^{level} times it) is not finite", Num(spacing[0]), Num(spacing[1]), Num(spacing[2]))]
    LevelSpacing { level: u32, spacing: [f64; 3] },
}

/// An error reading an input volume (raw, NRRD, NIfTI, MetaImage) for conversion.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
    #[error("{path}: unsupported: {what}")]
    Unsupported { path: PathBuf, what: String },
    #[error("{path}: truncated: expected {expected} bytes of voxel data, found {found}")]
    Truncated {
        path: PathBuf,
        expected: u64,
        found: u64,
    },
    #[error("{path}: {source}")]
    Geometry {
        path: PathBuf,
        #[source]
        source: GeometryError,
    },
}

/// An error writing a store.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{0}")]
    Geometry(#[from] GeometryError),
    /// The memory the writer needs (a slab of slices) could not be allocated.
    #[error("{path}: cannot allocate {bytes} bytes for {what}")]
    Alloc {
        path: PathBuf,
        bytes: u64,
        what: String,
    },
    #[error("interrupted")]
    Interrupted,
    /// The store just written in memory does not open again ([`crate::store_in_memory`]): the
    /// reader refused what the writer wrote, a bug in one of them (never bad input).
    #[error("the store just written does not read back: {0}")]
    Reopen(StoreError),
    /// The channels given cannot make one store (too many, or they disagree).
    #[error("{0}")]
    Channels(String),
}
