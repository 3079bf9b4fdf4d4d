//! [`Job`]: the request rank 0 parses from its command line and broadcasts to every rank.

use std::path::PathBuf;

use brickcast_request::{FrameSpec, SessionSpec};
use serde::{Deserialize, Serialize};

/// One distributed frame, in the request layer's serialisable terms: every rank opens
/// `input` with `session` and builds the frame from `frame` exactly as one process does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// A store file or URL (on a file system every rank sees), an OME-Zarr image read in
    /// place, or a self-describing volume file (bricked in memory by every rank).
    pub input: PathBuf,
    pub frame: FrameSpec,
    pub session: SessionSpec,
    /// Brick size for a volume file bricked in memory.
    pub brick: u32,
}

/// What rank 0 broadcasts: the job, or why there is none (its command line was refused),
/// so that every other rank stops too.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum JobMessage {
    Job(Box<Job>),
    Refused(String),
}
