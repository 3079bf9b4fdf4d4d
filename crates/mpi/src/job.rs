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
    /// Further inputs of a session (`serve`'s other stores: index 1, 2, … of
    /// [`crate::Step::Frame`]); every rank opens them too.
    #[serde(default)]
    pub more_inputs: Vec<PathBuf>,
    /// An OME-Zarr image's level, channel and time point (`--zarr-level`, `--channel`,
    /// `--time`; the defaults: level 0, channel 0, time 0).
    #[serde(default)]
    pub image: ImageSpec,
}

/// Which level, channel and time point of an OME-Zarr (or TIFF) input every rank reads.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSpec {
    pub zarr_level: u32,
    pub channel: Option<u64>,
    pub time: Option<u64>,
    /// Several channels of an OME-Zarr image read in place as one image (`--channels`):
    /// `Some(vec![])` every channel, else these, in this order; `None`: one channel.
    #[serde(default)]
    pub channels: Option<Vec<u64>>,
}

impl ImageSpec {
    /// The input options every rank opens its inputs with.
    pub fn options(&self) -> brickcast_request::InputOptions {
        brickcast_request::InputOptions {
            zarr_level: self.zarr_level,
            channel: self.channel,
            time: self.time,
            channels: self.channels.as_ref().map(|c| match c.is_empty() {
                true => brickcast_request::Channels::All,
                false => brickcast_request::Channels::These(c.clone()),
            }),
            ..brickcast_request::InputOptions::default()
        }
    }
}

impl Job {
    /// The inputs every rank opens, by index: `input`, then `more_inputs`.
    pub fn inputs(&self) -> impl Iterator<Item = &PathBuf> {
        std::iter::once(&self.input).chain(&self.more_inputs)
    }
}

/// What rank 0 broadcasts: the job, or why there is none (its command line was refused),
/// so that every other rank stops too.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum JobMessage {
    Job(Box<Job>),
    Refused(String),
}
